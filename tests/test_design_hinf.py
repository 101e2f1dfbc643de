"""Exact discrete-time H∞ norm (design.hinf) against a dense sweep, its tolerance and slycot."""

import numpy as np
import pytest

from etpc.design.hinf import fir_hinf_norm, frequency_response, hinf_bounds, hinf_norm


def random_system(rng):
    n, m, p = (int(v) for v in (rng.integers(1, 8), rng.integers(1, 3), rng.integers(1, 3)))
    A = rng.normal(size=(n, n))
    A *= rng.uniform(0.3, 0.995) / np.max(np.abs(np.linalg.eigvals(A)))
    B, C = rng.normal(size=(n, m)), rng.normal(size=(p, n))
    D = rng.normal(size=(p, m)) * rng.integers(0, 2)
    return A, B, C, D


def sweep(A, B, C, D, points, lo=0.0, hi=np.pi):
    """Dense-grid peak: a lower estimate of the norm, by definition (vectorised)."""
    z = np.exp(1j * np.linspace(lo, hi, points))[:, None, None]
    G = C @ np.linalg.solve(z * np.eye(A.shape[0]) - A, np.broadcast_to(B, (points,) + B.shape))
    return float(np.linalg.norm(G + D, 2, axis=(1, 2)).max())


@pytest.mark.parametrize("seed", range(40))
def test_bounds_bracket_the_dense_sweep(seed):
    A, B, C, D = random_system(np.random.default_rng(seed))
    tol = 1e-10
    b = hinf_bounds(A, B, C, D, tol=tol)
    assert b.lower <= b.upper <= b.lower * (1 + 2 * tol) * (1 + 1e-15)
    # The lower value is attained at the reported frequency ...
    assert np.linalg.norm(frequency_response(A, B, C, D, b.theta), 2) == pytest.approx(
        b.lower, rel=1e-12)
    # ... and no frequency of a dense grid exceeds the upper value.
    assert sweep(A, B, C, D, 4001) <= b.upper * (1 + 1e-12)


def test_sharp_resonance_found_where_a_coarse_grid_misses_it():
    # Poles at 0.9999 e^{±j 1.234}: a peak ~1e4 wide 1e-4 rad, between grid points.
    r, t = 0.9999, 1.234
    A = r * np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    B, C = np.array([[1.0], [0.0]]), np.array([[1.0, 0.0]])
    exact = hinf_norm(A, B, C)
    D = np.zeros((1, 1))
    assert exact > 5 * sweep(A, B, C, D, 2049)
    assert sweep(A, B, C, D, 20001, t - 1e-3, t + 1e-3) == pytest.approx(exact, rel=1e-6)


def test_agrees_with_python_control_slycot():
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    rng = np.random.default_rng(123)
    for _ in range(30):
        A, B, C, D = random_system(rng)
        ref = control.norm(control.ss(A, B, C, D, 1), "inf", tol=1e-12, method="slycot")
        assert hinf_norm(A, B, C, D) == pytest.approx(ref, rel=1e-8)


def test_fir_norm_matches_its_frequency_response():
    rng = np.random.default_rng(5)
    taps = rng.normal(size=(4, 2, 3))
    lags = np.arange(1, 5)
    resp = np.tensordot(np.exp(-1j * np.outer(np.linspace(0, np.pi, 20001), lags)), taps,
                        axes=1)
    dense = float(np.linalg.norm(resp, 2, axis=(1, 2)).max())
    mu = fir_hinf_norm(taps)
    assert dense <= mu * (1 + 1e-10) and mu == pytest.approx(dense, rel=1e-6)


def test_not_schur_is_infinite_or_refused():
    assert hinf_norm([[1.0]], [[1.0]], [[1.0]]) == float("inf")
    with pytest.raises(ValueError, match="A: not Schur"):
        hinf_bounds([[1.2]], [[1.0]], [[1.0]])
