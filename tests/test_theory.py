"""Derivations of docs/theory.md, checked against the paper's formulas written out term by term.

Each test recomputes a quantity from its definition in the paper ((6), (12)-(13), (67)) with
explicit matrix powers, on random plants, and checks an identity that docs/theory.md derives:

* section 4: Φ_k(h_1) + Φ_k(h_2) = Γ₁ u_{k−1} − Π_k, hence y = C z − CΓ₁ u_{k−1} + CΠ_k
  (the printed +CΓ₁ is refuted);
* sections 1, 3, 4b and 6: the ESO error ē = [z; χ] − ẑ̄ of the running controller obeys
  ē_{k+1} = (𝒜 − 𝒜^d ℒ 𝒞 𝒜^{−d}) ē_k + 𝒢 w_{d,k} + 𝒜^d ℒ (y_{k−d} − ỹ_{k−d}) for a general
  exosystem (r = 2 > q = 1), time-varying delays on both links, d below h_1, and arbitrary
  held measurements (the sign of the ρ̃ column);
* section 5: the steady-state K_w equals the one obtained from the plant's own equilibrium
  (because (A − I) Γ₁ = B − B̃).
"""

import numpy as np
import pytest
from numpy.linalg import inv, matrix_power
from scipy.signal import place_poles

from etpc.artstein import artstein
from etpc.controller import ETPController
from etpc.model import Gains, Plant
from etpc.steady_state import k_w_steady_state


def _phi_sum(A, B, u, k, h1, h2):
    """Φ_k(h_1) + Φ_k(h_2) of (13), term by term; u[j] = 0 for j < 0."""
    total = np.zeros(A.shape[0])
    for h in (h1, h2):
        for i in range(h):
            j = k - h + i
            if j >= 0:
                total += 0.5 * matrix_power(inv(A), i + 1) @ B @ u[j]
    return total


def _at(u, j):
    """u_j, zero before the start."""
    return u[j] if j >= 0 else np.zeros(u.shape[1])


def _pi(A, B, u, k, h1, h2):
    """Π_k of (67), term by term, with u_{d,j} = u_j − u_{j−1}."""
    total = np.zeros(A.shape[0])
    for h in (h1, h2):
        for j in range(h):
            for f in range(1, h - j):
                u_d = _at(u, k - f) - _at(u, k - f - 1)
                total += 0.5 * matrix_power(inv(A), j + 1) @ B @ u_d
    return total


def _random_plant(rng, n, m):
    A = np.eye(n) + 0.15 * rng.normal(size=(n, n))
    return A, rng.normal(size=(n, m))


@pytest.mark.parametrize("h1, h2", [(1, 1), (2, 2), (1, 4), (0, 5), (3, 7)])
def test_phi_sum_is_gamma1_minus_pi_and_the_sign_of_c_gamma1(h1, h2):
    rng = np.random.default_rng(10 * h1 + h2)
    A, B = _random_plant(rng, 3, 2)
    C = rng.normal(size=(2, 3))
    art = artstein(A, B, h1, h2)
    u = rng.normal(size=(40, 2))
    x = rng.normal(size=3)
    worst_printed = 0.0
    for k in range(h2 + 1, 40):
        phi = _phi_sum(A, B, u, k, h1, h2)
        Pi = _pi(A, B, u, k, h1, h2)
        assert np.allclose(phi, art.Gamma1 @ u[k - 1] - Pi, rtol=0, atol=1e-10)
        # y = C x with x = z − Φ sum (12): the y row of H̄ is [C, −CΓ₁, 0] plus CΠ_k.
        z = x + phi
        y = C @ x
        assert np.allclose(y, C @ z - C @ art.Gamma1 @ u[k - 1] + C @ Pi, atol=1e-10)
        printed = C @ z + C @ art.Gamma1 @ u[k - 1] + C @ Pi
        worst_printed = max(worst_printed, float(np.abs(printed - y).max()))
    if h2 > 0:
        assert worst_printed > 1e-3


def _oscillator_plant(rng):
    """n = 3, m = 2, p = 2, q = 1 and a harmonic exosystem r = 2 (C_w is 1 x 2, not I)."""
    A = 0.97 * np.eye(3) + 0.05 * rng.normal(size=(3, 3))
    B = 0.3 * rng.normal(size=(3, 2))
    th = 0.3
    Aw = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])
    return Plant(A=A, B=B, F=rng.normal(size=(3, 1)), C=rng.normal(size=(2, 3)),
                 Cs=rng.normal(size=(1, 3)), Ts=0.01, Aw=Aw, Cw=[[1.0, 0.5]])


def _gains(plant):
    K = -place_poles(plant.A, plant.B, [0.8, 0.85, 0.9]).gain_matrix
    L = place_poles(plant.A_aug.T, plant.C_aug.T, [0.7, 0.75, 0.8, 0.85, 0.9]).gain_matrix.T
    return Gains(K, L, [[0.2], [-0.1]])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_eso_error_recursion_general_exosystem(seed):
    rng = np.random.default_rng(seed)
    plant = _oscillator_plant(rng)
    sc, ca = (1, 4), (1, 3)
    ctrl = ETPController(plant, _gains(plant), sc, ca, sigma_u=0.0, omega_u=np.eye(2))
    Aa, Ca, A, B, C = plant.A_aug, plant.C_aug, plant.A, plant.B, plant.C
    L = ctrl.L
    steps = 50
    x = np.zeros((steps + 1, 3))
    x[0] = rng.normal(size=3)
    chi = np.zeros((steps + 1, 2))
    chi[0] = rng.normal(size=2)
    u = np.zeros((steps, 2))
    u_bar = np.zeros((steps, 2))
    y_sent = np.zeros((steps, 2))
    e = np.zeros((steps + 1, 5))
    d_used = np.zeros(steps, dtype=int)
    for k in range(steps):
        e[k] = np.concatenate([x[k] + _phi_sum(A, B, u, k, *ca), chi[k]]) - ctrl.z_hat
        # Held sensor values: the true output plus an arbitrary hold error (18).
        y_sent[k] = C @ x[k] + 0.05 * rng.normal(size=2)
        d = min(int(rng.integers(0, sc[1] + 1)), k)  # 0 is below h_1 = 1 (section 6)
        d_used[k] = d
        _, u[k], _ = ctrl.step(k, k - d, y_sent[k - d], np.zeros(1))
        lag = int(rng.integers(ca[0], ca[1] + 1))
        u_bar[k] = u[k - lag] if k >= lag else 0.0
        ctrl.record_applied(k, u_bar[k])
        x[k + 1] = A @ x[k] + B @ u_bar[k] + plant.F @ plant.Cw @ chi[k]
        chi[k + 1] = plant.Aw @ chi[k]
    e[steps] = np.concatenate([x[steps] + _phi_sum(A, B, u, steps, *ca), chi[steps]]) \
        - ctrl.z_hat
    scale = max(1.0, np.abs(e).max())
    assert scale < 1e3  # a bounded run, so a relative tolerance means something
    for k in range(steps):
        d = d_used[k]
        AdL = matrix_power(Aa, d) @ L
        g_wd = B @ (u_bar[k] - 0.5 * (_at(u, k - ca[0]) + _at(u, k - ca[1])))  # G w_d (6), §3
        hold = C @ x[k - d] - y_sent[k - d]  # √σ_y ρ_{k−d} of (52)
        pred = ((Aa - AdL @ Ca @ matrix_power(inv(Aa), d)) @ e[k]
                + np.concatenate([g_wd, np.zeros(2)]) + AdL @ hold)
        assert np.abs(pred - e[k + 1]).max() / scale < 1e-9, k


@pytest.mark.parametrize("h1, h2", [(0, 0), (2, 2), (1, 5)])
def test_k_w_is_the_plants_own_equilibrium(h1, h2):
    rng = np.random.default_rng(h1 + 7 * h2)
    A, B = _random_plant(rng, 3, 1)
    plant = Plant(A=A, B=B, F=rng.normal(size=(3, 1)), C=rng.normal(size=(1, 3)),
                  Cs=rng.normal(size=(1, 3)), Ts=0.1)
    K = -place_poles(A, B, [0.5, 0.6, 0.7]).gain_matrix
    art = artstein(A, B, h1, h2)
    Kz = art.k_z(K)
    # Delay-free equilibrium of (1) for ω = 1 with C_s x = 0, then z = x + Γ₁ u.
    M = np.block([[A - np.eye(3), B], [plant.Cs, np.zeros((1, 1))]])
    xu = np.linalg.solve(M, np.concatenate([-plant.F[:, 0], [0.0]]))
    x_ss, u_ss = xu[:3], xu[3:]
    z_ss = x_ss + art.Gamma1 @ u_ss
    assert np.allclose(k_w_steady_state(plant, Kz, art)[:, 0], u_ss - Kz @ z_ss, atol=1e-9)
