"""Step (i) of the CCL algorithm: starting gains K, ℒ and K_w (Section 5.1, docs/theory.md §5).

K makes A + BK Schur (discrete LQR or pole placement), ℒ makes 𝒜 − ℒ𝒞 Schur (pole placement
on the dual pair), and K_w nulls the steady-state effect of a step disturbance on y_s, with the
same formula the controller uses (:func:`etpc.steady_state.k_w_steady_state`).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are
from scipy.signal import place_poles

from etpc import checks
from etpc.artstein import artstein
from etpc.model import ModelError, as_matrix
from etpc.steady_state import k_w_steady_state
from etpc.steady_state import steady_state_maps as ss_maps

from .interconnection import DesignError

__all__ = ["dlqr_gain", "placed_state_feedback", "placed_observer", "steady_state_k_w",
           "steady_state_maps"]


def dlqr_gain(plant, Q=None, R=None):
    """K of the discrete LQR for (A, B), sign convention u = K x.

    Parameters
    ----------
    plant : etpc.model.Plant
    Q, R : array_like, optional
        Weights (default I_n, I_m).

    Returns
    -------
    ndarray, m x n

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> from etpc.runner import plant_from
    >>> p = plant_from(load_scenario("example1"))
    >>> K = dlqr_gain(p)
    >>> bool(np.max(np.abs(np.linalg.eigvals(p.A + p.B @ K))) < 1)
    True
    """
    A, B = plant.A, plant.B
    Q = np.eye(plant.n) if Q is None else as_matrix(Q, "Q", plant.n, plant.n)
    R = np.eye(plant.m) if R is None else as_matrix(R, "R", plant.m, plant.m)
    X = solve_discrete_are(A, B, Q, R)
    return -np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A)


def _poles(poles, count, name):
    poles = np.atleast_1d(np.asarray(poles, dtype=complex))
    if poles.size != count or np.any(np.abs(poles) >= 1):
        raise DesignError(f"{name}: expected {count} poles inside the unit circle, got "
                          f"{poles.tolist()}")
    return poles.real if np.all(poles.imag == 0) else poles


def placed_state_feedback(plant, poles):
    """K with eig(A + BK) = ``poles`` (n values, |λ| < 1)."""
    res = place_poles(plant.A, plant.B, _poles(poles, plant.n, "poles"))
    return -res.gain_matrix


def placed_observer(plant, poles):
    """ℒ with eig(𝒜 − ℒ𝒞) = ``poles`` (n + r values, |λ| < 1); the dual of pole placement.

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> from etpc.runner import plant_from
    >>> p = plant_from(load_scenario("example1"))
    >>> L = placed_observer(p, [0.5, 0.6, 0.7])
    >>> np.sort(np.linalg.eigvals(p.A_aug - L @ p.C_aug).real).round(6).tolist()
    [0.5, 0.6, 0.7]
    """
    Aa, Ca = plant.A_aug, plant.C_aug
    res = place_poles(Aa.T, Ca.T, _poles(poles, Aa.shape[0], "observer poles"))
    return res.gain_matrix.T


def steady_state_k_w(plant, K, ca_bounds):
    """K_w of docs/theory.md §5 for state feedback K and CA bounds (h_1, h_2)."""
    h1, h2 = checks.delay_bounds(ca_bounds, "network.ca.bounds", error=DesignError)
    art = artstein(plant.A, plant.B, h1, h2)
    return k_w_steady_state(plant, art.k_z(as_matrix(K, "K", plant.m, plant.n)), art)


def steady_state_maps(plant, art):
    """(Z, U) with K_w = U − K_z Z the steady-state K_w for every K (docs/theory.md §5).

    The joint steady-state solve of :func:`etpc.steady_state.steady_state_maps`; K_w is then
    affine in K, which is what lets the CCL keep K_w on its steady-state value.
    """
    try:
        Z, U, _ = ss_maps(plant, art)
    except ModelError as exc:
        raise DesignError(f"design.ccl.k_w: {exc}; use \"free\"") from None
    return Z, U
