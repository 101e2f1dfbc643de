"""Artstein's reduction (11)-(13), (15) and docs/theory.md, section 3, checked on simulated
signals."""

import numpy as np
import pytest

from etpc.artstein import artstein, omega_coefficients


def _plant(rng, n=3, m=2):
    A = np.eye(n) + 0.1 * rng.normal(size=(n, n))
    return A, rng.normal(size=(n, m))


@pytest.mark.parametrize("h1, h2", [(0, 0), (2, 2), (1, 3), (1, 17)])
def test_z_dynamics_match_theory_section3(h1, h2):
    """z_{k+1} = A z_k + B̃ u_k + B(u_{k−d_k} − ½(u_{k−h1} + u_{k−h2})) + F w_k, to 1e-9."""
    rng = np.random.default_rng(h1 * 31 + h2)
    A, B = _plant(rng)
    F = rng.normal(size=(3, 1))
    art = artstein(A, B, h1, h2)
    steps, lag = 60, h2 + 1
    u = rng.normal(size=(steps + lag, 2))
    w = rng.normal(size=(steps + lag, 1))
    d = rng.integers(h1, h2 + 1, size=steps + lag)
    x = np.zeros(3)
    uk = lambda j: u[j] if j >= 0 else np.zeros(2)  # noqa: E731
    z_of = lambda k, x: x + art.phi_sum([uk(k - j) for j in range(1, h2 + 1)]) if h2 else x  # noqa: E731
    for k in range(steps):
        z = z_of(k, x)
        x_next = A @ x + B @ uk(k - d[k]) + F @ w[k]
        pred = (A @ z + art.B_tilde @ uk(k) + B @ (uk(k - d[k]) - 0.5 * (uk(k - h1) + uk(k - h2)))
                + F @ w[k])
        assert np.allclose(z_of(k + 1, x_next), pred, atol=1e-9)
        x = x_next


def test_gamma1_identity_and_kz():
    rng = np.random.default_rng(1)
    A, B = _plant(rng)
    art = artstein(A, B, 1, 5)
    assert np.allclose((A - np.eye(3)) @ art.Gamma1, B - art.B_tilde)
    K = rng.normal(size=(2, 3))
    Ai = np.linalg.inv(A)
    assert np.allclose(art.k_z(K), 2 * K @ np.linalg.inv(np.linalg.matrix_power(Ai, 1)
                                                         + np.linalg.matrix_power(Ai, 5)))
    assert np.allclose(art.G, 2 * B)


def test_omega_coefficients_are_powers():
    rng = np.random.default_rng(2)
    A, B = _plant(rng)
    c = omega_coefficients(A, B, 4)
    assert np.allclose(c[3], np.linalg.matrix_power(A, 3) @ B)


def test_bad_bounds():
    with pytest.raises(ValueError, match="h1=3, h2=2"):
        artstein(np.eye(2), np.ones((2, 1)), 3, 2)
