"""Exact H∞ norms of discrete-time LTI systems (symplectic-pencil level-set iteration).

For x⁺ = A x + B w, y = C x + D w with A Schur, γ > σ_max(D) is a singular value of
G(e^{jθ}) = C (e^{jθ} I − A)^{−1} B + D exactly when e^{jθ} is a generalised eigenvalue of the
pencil z E − F (derived from G~(z) G(z) w = γ² w, with the adjoint state p):

    E = [[I, 0, 0], [CᵀC, Aᵀ, CᵀD], [0, 0, 0]],   F = [[A, 0, B], [0, I, 0], [DᵀC, Bᵀ, DᵀD − γ²I]].

:func:`hinf_bounds` is the level-set iteration of Boyd–Balakrishnan / Bruinsma–Steinbuch: start
from σ_max at a few frequencies (θ = 0, π, the pole angles), put the level just above the best
value found, read off the unit-circle eigenvalues of the pencil (the frequencies where
σ_max crosses the level) and evaluate σ_max at the midpoints between them; when no eigenvalue
lies on the circle the level is an upper bound. The lower value is σ_max at an actual
frequency, so it never exceeds the norm (up to rounding); the gap to the upper value is below
the relative tolerance. Used for μ of Lemma 2 (the FIR u_d ↦ Π_k of (67)) and for the exact
lower bounds on Theorem 1's γ (docs/theory.md §9).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["HinfBounds", "hinf_bounds", "hinf_norm", "fir_hinf_norm", "frequency_response"]


class HinfBounds(NamedTuple):
    """``lower <= ‖G‖∞ <= upper``; ``lower`` = σ_max(G(e^{j theta}))."""

    lower: float
    upper: float
    theta: float


def frequency_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                       theta: float) -> np.ndarray:
    """G(e^{jθ}) = C (e^{jθ} I − A)^{−1} B + D."""
    eye = np.eye(A.shape[0])
    return C @ np.linalg.solve(np.exp(1j * theta) * eye - A, B) + D


def _sigma(A, B, C, D, theta):
    return float(np.linalg.norm(frequency_response(A, B, C, D, theta), 2))


def _crossings(A, B, C, D, gamma, circle_tol):
    """Angles θ ∈ [0, π] where γ is a singular value of G(e^{jθ}) (unit-circle eigenvalues)."""
    # scipy only when a norm is computed: the CLI imports this package to build its parser.
    from scipy.linalg import eigvals

    n, m = A.shape[0], B.shape[1]
    zn, znm = np.zeros((n, n)), np.zeros((n, m))
    E = np.block([[np.eye(n), zn, znm], [C.T @ C, A.T, C.T @ D],
                  [np.zeros((m, 2 * n + m))]])
    F = np.block([[A, zn, B], [zn, np.eye(n), znm],
                  [D.T @ C, B.T, D.T @ D - gamma ** 2 * np.eye(m)]])
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = eigvals(F, E)
    lam = lam[np.isfinite(lam)]
    on = lam[np.abs(np.abs(lam) - 1.0) < circle_tol]
    return np.sort(np.abs(np.angle(on)))


def hinf_bounds(A, B, C, D=None, tol: float = 1e-10, max_iter: int = 50) -> HinfBounds:
    """Lower and upper bound on the H∞ norm, ``upper <= lower (1 + 2 tol)`` on return.

    Parameters
    ----------
    A, B, C, D : array_like
        Discrete-time realization; A must be Schur (spectral radius < 1).
    tol : float
        Relative gap between the two bounds.
    max_iter : int
        Level-set iterations (each one converges quadratically near the peak).

    Returns
    -------
    HinfBounds

    Raises
    ------
    ValueError
        ``A`` not Schur, or no convergence within ``max_iter``.

    Examples
    --------
    >>> b = hinf_bounds([[0.5]], [[1.0]], [[1.0]])
    >>> round(b.lower, 12), b.upper >= 2.0, b.theta
    (2.0, True, 0.0)
    """
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else np.atleast_2d(
        np.asarray(D, dtype=float))
    if A.shape[0] == 0:
        s = float(np.linalg.norm(D, 2))
        return HinfBounds(s, s, 0.0)
    poles = np.linalg.eigvals(A)
    if np.max(np.abs(poles)) >= 1:
        raise ValueError("A: not Schur (spectral radius >= 1), the H∞ norm is infinite")
    candidates = [0.0, np.pi] + [abs(float(np.angle(z))) for z in poles]
    lower, theta = max((_sigma(A, B, C, D, t), t) for t in candidates)
    lower = max(lower, float(np.linalg.norm(D, 2)))
    if lower == 0.0:
        return HinfBounds(0.0, 0.0, 0.0)
    for _ in range(max_iter):
        level = lower * (1 + 2 * tol)
        angles = _crossings(A, B, C, D, level, circle_tol=1e-7)
        if angles.size == 0:
            return HinfBounds(lower, level, theta)
        # σ_max exceeds the level somewhere between crossings: try every midpoint.
        mids = 0.5 * (angles[:-1] + angles[1:]) if angles.size > 1 else angles
        best = max((_sigma(A, B, C, D, t), t) for t in np.concatenate([mids, angles]))
        if best[0] <= lower:
            # Crossings found but no higher point: the peak is flat within rounding.
            return HinfBounds(lower, level, theta)
        lower, theta = best
    raise ValueError(f"hinf_bounds: no convergence in {max_iter} iterations")


def hinf_norm(A, B, C, D=None, tol: float = 1e-10) -> float:
    """H∞ norm of x⁺ = A x + B w, y = C x + D w (``inf`` when A is not Schur).

    Returns the attained lower value of :func:`hinf_bounds` (within ``tol`` relative).

    Examples
    --------
    >>> round(hinf_norm(np.array([[0.5]]), np.array([[1.0]]), np.array([[1.0]])), 9)
    2.0
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    if A.size and np.max(np.abs(np.linalg.eigvals(A))) >= 1:
        return float("inf")
    return hinf_bounds(A, B, C, D, tol).lower


def fir_hinf_norm(taps, tol: float = 1e-10) -> float:
    """H∞ norm of the FIR operator v_k = Σ_f taps[f-1] u_{k-f} (a shift-register realization).

    Parameters
    ----------
    taps : ndarray (F, rows, cols)
        ``taps[f-1]`` multiplies u_{k-f}; an empty stack gives 0.

    Examples
    --------
    >>> round(fir_hinf_norm(np.array([[[1.0]], [[-1.0]]])), 12)
    2.0
    """
    taps = np.asarray(taps, dtype=float)
    if taps.size == 0 or not np.any(taps):
        return 0.0
    F, rows, cols = taps.shape
    A = np.zeros((F * cols, F * cols))
    A[cols:, :-cols] = np.eye((F - 1) * cols)
    B = np.vstack([np.eye(cols), np.zeros(((F - 1) * cols, cols))])
    C = np.hstack(list(taps))
    return hinf_norm(A, B, C, tol=tol)
