"""H∞ norms of small discrete-time LTI operators, by their frequency response.

Two uses: μ of Lemma 2 (the FIR operator u_d ↦ Π_k of (67), notes section 4) and the independent
lower bound on Theorem 1's γ (notes section 9.3). Both are the peak over θ ∈ [0, π] of the
largest singular value of a frequency response, found on a dense grid and refined by a bounded
scalar search around the best grid points. The result never exceeds the true norm by more than
rounding; it is below it by at most the refinement tolerance (~1e−10 relative for these
smooth, low-order responses).
"""

from __future__ import annotations

import numpy as np

__all__ = ["peak_gain", "hinf_norm", "fir_hinf_norm"]


def peak_gain(response, grid=2049, refine=5):
    """max over θ ∈ [0, π] of σ_max(response(θ)).

    Parameters
    ----------
    response : callable
        θ ↦ complex matrix (the frequency response at e^{jθ}).
    grid : int
        Number of grid points on [0, π].
    refine : int
        Number of best grid points refined by a bounded scalar search.

    Returns
    -------
    float

    Examples
    --------
    >>> round(peak_gain(lambda t: np.array([[1 + np.exp(-1j * t)]])), 12)
    2.0
    """
    # scipy only when a norm is computed: the CLI imports this package to build its parser.
    from scipy.optimize import minimize_scalar

    thetas = np.linspace(0.0, np.pi, grid)
    gains = np.array([np.linalg.norm(response(t), 2) for t in thetas])
    best = float(gains.max())
    step = thetas[1] - thetas[0]
    for i in np.argsort(gains)[::-1][:refine]:
        lo, hi = max(thetas[i] - step, 0.0), min(thetas[i] + step, np.pi)
        res = minimize_scalar(lambda t: -np.linalg.norm(response(t), 2), bounds=(lo, hi),
                              method="bounded", options={"xatol": 1e-12})
        best = max(best, -float(res.fun))
    return best


def hinf_norm(A, B, C, D=None, grid=2049):
    """H∞ norm of x+ = A x + B w, y = C x + D w (A must be Schur; ``inf`` otherwise).

    Examples
    --------
    >>> round(hinf_norm(np.array([[0.5]]), np.array([[1.0]]), np.array([[1.0]])), 9)
    2.0
    """
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else np.atleast_2d(D)
    if np.max(np.abs(np.linalg.eigvals(A))) >= 1:
        return float("inf")
    eye = np.eye(A.shape[0])
    return peak_gain(lambda t: C @ np.linalg.solve(np.exp(1j * t) * eye - A, B) + D, grid)


def fir_hinf_norm(taps, grid=2049):
    """H∞ norm of the FIR operator v_k = Σ_f taps[f-1] u_{k-f}.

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
    lags = np.arange(1, len(taps) + 1)
    return peak_gain(lambda t: np.tensordot(np.exp(-1j * t * lags), taps, axes=1), grid)
