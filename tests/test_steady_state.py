"""K_w of the steady-state condition (docs/theory.md, section 5) on random plants.

The reference is exact: every float datum (A, B̃, Γ₁, K_z, F, C_s and the computed K_w) is a
rational number, and the closed-loop steady state x_∞ = z_∞ − Γ₁ u_∞ with
(I − A − B̃K_z) z_∞ = (F + B̃K_w) ω is solved in ``fractions.Fraction`` arithmetic, so the
residual C_s x_∞ is that of the returned K_w, with no rounding of the check itself. A closed
loop of the delayed plant (Artstein predictor from its Φ sums, not from Γ₁) simulated to steady
state confirms it.
"""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.signal import place_poles

from etpc.artstein import artstein
from etpc.model import ModelError, Plant
from etpc.steady_state import (
    KW_WARN_CONDITION,
    KwConditionWarning,
    k_w_solution,
    k_w_steady_state,
)

BOUNDS = [(1, 3), (2, 5)]


def random_case(seed, h):
    """Plant with n = 2..4, m = q = p_s in 1..2, often unstable, F ≠ B, C_s ≠ C; placed K."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 5))
    m = int(rng.integers(1, 3))
    q = int(rng.integers(1, 3))
    # Eigenvalues of modulus 0.5..1.3 (about half the plants unstable), a complex pair at
    # times, in a random basis: A^{−h} stays moderate, as for a sampled physical plant.
    lam = rng.uniform(0.5, 1.3, size=n) * rng.choice([-1.0, 1.0], size=n, p=[0.2, 0.8])
    D = np.diag(lam)
    if rng.random() < 0.4:
        r, t = rng.uniform(0.5, 1.2), rng.uniform(0.1, 1.0)
        D[:2, :2] = r * np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    V = np.eye(n) + 0.5 * rng.normal(size=(n, n))
    A = V @ D @ np.linalg.inv(V)
    B = rng.normal(size=(n, m))
    F = rng.normal(size=(n, q))
    C = rng.normal(size=(int(rng.integers(1, 3)), n))
    Cs = rng.normal(size=(m, n))
    plant = Plant(A=A, B=B, F=F, C=C, Cs=Cs, Ts=0.1)
    # Closed-loop poles up to 0.99: lightly damped loops make the resolvent ill-conditioned.
    poles = rng.uniform(-0.9, 0.99, size=n)
    K = -place_poles(A, B, poles).gain_matrix
    art = artstein(A, B, *h)
    return plant, K, art


def exact_solve(M, rhs):
    """Gaussian elimination in rationals: M X = rhs, M square (list of lists of Fraction)."""
    n = len(M)
    aug = [list(M[i]) + list(rhs[i]) for i in range(n)]
    for col in range(n):
        piv = next(i for i in range(col, n) if aug[i][col] != 0)
        aug[col], aug[piv] = aug[piv], aug[col]
        for i in range(n):
            if i != col and aug[i][col] != 0:
                f = aug[i][col] / aug[col][col]
                aug[i] = [a - f * b for a, b in zip(aug[i], aug[col])]
    return [[a / aug[i][i] for a in aug[i][n:]] for i in range(n)]


def fr(M):
    return [[Fraction(float(v)) for v in row] for row in np.atleast_2d(M)]


def mat(X, Y):
    return [[sum(a * b for a, b in zip(row, col)) for col in zip(*Y)] for row in X]


def add(X, Y, s=1):
    return [[a + s * b for a, b in zip(r1, r2)] for r1, r2 in zip(X, Y)]


def exact_residual(plant, Kz, art, Kw):
    """max_j |C_s x_∞(e_j)| / max_j |C_s x_∞(e_j)| at K_w = 0, exactly (module docstring)."""
    n = plant.n
    A, Bt, G1, Kzf, F, Cs = map(fr, (plant.A, art.B_tilde, art.Gamma1, Kz, plant.F, plant.Cs))
    eye = [[Fraction(int(i == j)) for j in range(n)] for i in range(n)]
    M = add(add(eye, A, -1), mat(Bt, Kzf), -1)

    def ys(Kwf):
        z = exact_solve(M, add(F, mat(Bt, Kwf)))
        x = add(z, mat(G1, add(mat(Kzf, z), Kwf)), -1)
        return mat(Cs, x)

    res = ys(fr(Kw))
    free = ys([[Fraction(0)] * plant.q for _ in range(plant.m)])
    num = max(abs(v) for row in res for v in row)
    den = max(abs(v) for row in free for v in row)
    return float(num / den)


@settings(max_examples=200, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), h=st.sampled_from(BOUNDS))
def test_k_w_nulls_the_steady_state_exactly(seed, h):
    plant, K, art = random_case(seed, h)
    Kz = art.k_z(K)
    sol = k_w_solution(plant, Kz, art)
    assert exact_residual(plant, Kz, art, sol.k_w) <= 1e-9


def simulate_ys(plant, K, art, Kw, d, steps):
    """y_s after ``steps`` samples of the delayed plant x⁺ = A x + B u_{k−d} + F ω, ω = e_j,
    u = K_z (x + Φ_k(h_1) + Φ_k(h_2)) + K_w ω (Artstein predictor (12) from its Φ sums)."""
    n, m, q = plant.n, plant.m, plant.q
    Kz = art.k_z(K)
    out = np.zeros((plant.ps, q))
    for j in range(q):
        w = np.eye(q)[:, j]
        x = np.zeros(n)
        past = np.zeros((art.h2 + 1, m))   # past[l-1] = u_{k-l}
        for _ in range(steps):
            z = x + np.einsum("lnm,lm->n", art.phi, past[:art.h2])
            u = Kz @ z + Kw @ w
            past = np.vstack([u, past[:-1]])   # now past[l] = u_{k-l}
            x = plant.A @ x + plant.B @ past[d] + plant.F @ w
        out[:, j] = plant.Cs @ x
    return out


def loop_matrix(plant, K, art, d):
    """State matrix of that loop in [x; u_{k−1}; ...; u_{k−h_2}] (for its spectral radius)."""
    n, m, h2 = plant.n, plant.m, art.h2
    Kz = art.k_z(K)
    N = n + h2 * m
    Fu = np.zeros((m, N))   # u_k as a function of the state
    Fu[:, :n] = Kz
    for lag in range(1, h2 + 1):
        Fu[:, n + (lag - 1) * m:n + lag * m] = Kz @ art.phi[lag - 1]
    T = np.zeros((N, N))
    T[:n, :n] = plant.A
    Bd = Fu if d == 0 else np.eye(N)[n + (d - 1) * m:n + d * m]
    T[:n] += plant.B @ Bd
    T[n:n + m] = Fu
    T[n + m:, n:N - m] = np.eye((h2 - 1) * m)
    return T


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), h=st.sampled_from(BOUNDS))
def test_simulated_closed_loop_reaches_the_steady_state(seed, h):
    plant, K, art = random_case(seed, h)
    Kw = k_w_solution(plant, art.k_z(K), art).k_w
    # The constant actual CA delay for which the loop decays fastest; the steady state does
    # not depend on which delay in [h_1, h_2] it is (w_d = 0 at constant u).
    rho, d = min((np.max(np.abs(np.linalg.eigvals(loop_matrix(plant, K, art, d)))), d)
                 for d in range(h[0], h[1] + 1))
    if rho > 0.97:
        return   # too slow to reach steady state in a test
    steps = int(np.ceil(np.log(1e-14) / np.log(max(rho, 1e-3)))) + 50
    free = simulate_ys(plant, K, art, np.zeros_like(Kw), d, steps)
    ys = simulate_ys(plant, K, art, Kw, d, steps)
    assert np.max(np.abs(ys)) <= 1e-8 * np.max(np.abs(free))


def test_f_differs_from_b_matters():
    """With F ≠ B the disturbance enters elsewhere: K_w for F must not reject B[:, :q]."""
    plant, K, art = random_case(7, (1, 3))
    assert not np.allclose(plant.F, plant.B[:, :plant.q])
    Kw = k_w_solution(plant, art.k_z(K), art).k_w
    other = Plant(A=plant.A, B=plant.B, F=plant.B[:, :plant.q], C=plant.C, Cs=plant.Cs, Ts=0.1)
    assert exact_residual(other, art.k_z(K), art, Kw) > 1e-3


def test_m_not_equal_ps_is_seen():
    rng = np.random.default_rng(3)
    A = np.diag([0.9, 1.1, 0.8])
    B, F = rng.normal(size=(3, 2)), rng.normal(size=(3, 1))
    K = -place_poles(A, B, [0.5, 0.6, 0.7]).gain_matrix
    art = artstein(A, B, 1, 3)
    # m = 2 > p_s = 1: a family of exact K_w; the minimum-norm one, flagged and warned.
    wide = Plant(A=A, B=B, F=F, C=np.eye(3), Cs=[[1.0, 0.5, 0.0]], Ts=0.1)
    assert k_w_solution(wide, art.k_z(K), art).least_squares
    with pytest.warns(KwConditionWarning, match="minimum-norm"):
        Kw = k_w_steady_state(wide, art.k_z(K), art)
    assert exact_residual(wide, art.k_z(K), art, Kw) <= 1e-9
    # m = 1 < p_s = 2: no exact K_w; an error unless least squares is asked for.
    b1 = B[:, :1]
    K1 = -place_poles(A, b1, [0.5, 0.6, 0.7]).gain_matrix
    art1 = artstein(A, b1, 1, 3)
    tall = Plant(A=A, B=b1, F=F, C=np.eye(3), Cs=[[1.0, 0.5, 0.0], [0.0, 1.0, 1.0]], Ts=0.1)
    with pytest.raises(ModelError, match=r"p_s = 2 regulated outputs at 0 with m = 1"):
        k_w_solution(tall, art1.k_z(K1), art1)
    sol = k_w_solution(tall, art1.k_z(K1), art1, least_squares=True)
    assert sol.least_squares and 0 < sol.residual < 1
    with pytest.warns(KwConditionWarning, match="least-squares"):
        k_w_steady_state(tall, art1.k_z(K1), art1, least_squares=True)


def test_singular_steady_state_is_refused_with_its_condition():
    # C_s ⊥ the DC direction: C_s (I − A)⁻¹ B = 0 for this plant, so y_s cannot be steered.
    A = np.diag([0.5, 0.8])
    B = np.array([[1.0], [0.0]])
    plant = Plant(A=A, B=B, F=[[1.0], [1.0]], C=[[1.0, 1.0]], Cs=[[0.0, 1.0]], Ts=0.1)
    art = artstein(A, B, 1, 3)
    with pytest.raises(ModelError, match=r"singular to working precision \(condition number"):
        k_w_solution(plant, art.k_z([[-0.1, 0.0]]), art)


def test_ill_conditioned_warns_and_reports_the_condition():
    # A DC gain of 1e-7 from u to y_s: solvable, but K_w is huge and fragile.
    A = np.diag([0.5, 0.8])
    B = np.array([[1.0], [1e-7]])
    plant = Plant(A=A, B=B, F=[[1.0], [1.0]], C=[[1.0, 1.0]], Cs=[[0.0, 1.0]], Ts=0.1)
    art = artstein(A, B, 1, 1)
    sol = k_w_solution(plant, art.k_z([[-0.1, 0.0]]), art)
    assert sol.ill_conditioned and sol.condition > KW_WARN_CONDITION
    with pytest.warns(KwConditionWarning, match="ill-conditioned"):
        k_w_steady_state(plant, art.k_z([[-0.1, 0.0]]), art)


def test_summary_reports_the_condition_of_the_auto_k_w():
    """``k_w_condition`` in every run's summary: the auto K_w's (equilibrated) condition
    number, which a user reads to know how far K_w can be trusted; None for a given K_w."""
    from etpc.runner import simulate_scenario
    from etpc.scenario import load_scenario
    scn = load_scenario("example2", [("run.duration", 1.0)])
    auto = simulate_scenario(scn, "proposed").summary
    assert auto["k_w_auto"] and 1 <= auto["k_w_condition"] < KW_WARN_CONDITION
    given = load_scenario("example2", [("run.duration", 1.0), ("controller.k_w", [[-1.4]])])
    assert simulate_scenario(given, "proposed").summary["k_w_condition"] is None
