"""Steady-state gains: K_w for step-disturbance rejection and set-point feed-forward.

Both come from the steady state of the Artstein-reduced loop (notes, sections 5 and 8) and are
shared by every controller kind: the no-compensation scheme of Remark 2 is the same formula with
h_1 = h_2 = 0, where K_z = K, B̃ = B and Γ₁ = 0.
"""

from __future__ import annotations

import numpy as np

from .model import ModelError

__all__ = ["k_w_steady_state", "setpoint_feedforward"]


def _closed_loop_resolvent(plant, Kz, art):
    n = plant.n
    M = np.eye(n) - plant.A - art.B_tilde @ Kz
    if np.linalg.cond(M) > 1e12:
        raise ModelError("controller.K: I − A − B̃K_z is singular; the steady state is not unique")
    return np.linalg.inv(M)


def k_w_steady_state(plant, Kz, art):
    """K_w that nulls the steady-state effect of a constant ω on y_s (notes, section 5).

    In steady state, with the ESO converged and w_d = 0,
    z = A z + B̃ u + F ω, u = K_z z + K_w ω, x = z − Γ₁ u, and C_s x = 0 is required.

    Parameters
    ----------
    plant : Plant
        The plant; its exosystem must describe constant ω (``Aw`` has only the eigenvalue 1
        on the modes that reach ω, checked as ``C_w (A_w − I) = 0``).
    Kz : ndarray, m x n
        K_z of (11) (K itself for Remark 2).
    art : Artstein
        Artstein matrices for the CA bounds (h_1 = h_2 = 0 for Remark 2).

    Returns
    -------
    ndarray, m x q

    Examples
    --------
    >>> import numpy as np
    >>> from etpc.model import Plant
    >>> from etpc.artstein import artstein
    >>> p = Plant(A=[[1.0101, 0.06], [0, 0.99]], B=[0.1035, 0.0995], F=[0.1035, 0.0995],
    ...           C=[[1, 1]], Cs=[[0, 1]], Ts=0.1)
    >>> a = artstein(p.A, p.B, 2, 2)
    >>> round(float(k_w_steady_state(p, a.k_z([[-0.2951, -0.4439]]), a)[0, 0]), 4)
    -1.1511
    """
    if not np.allclose(plant.Cw @ (plant.Aw - np.eye(plant.r)), 0):
        raise ModelError(
            "controller.k_w: 'auto' needs a step-type exosystem (C_w (A_w − I) = 0); give K_w"
        )
    Kz = np.asarray(Kz, dtype=float)
    Minv = _closed_loop_resolvent(plant, Kz, art)
    left = np.eye(plant.n) - art.Gamma1 @ Kz
    T = plant.Cs @ (left @ Minv @ art.B_tilde - art.Gamma1)
    rhs = -plant.Cs @ left @ Minv @ plant.F
    if np.linalg.matrix_rank(T) < plant.ps:
        raise ModelError("controller.k_w: y_s cannot be steered by u in steady state; give K_w")
    return np.linalg.lstsq(T, rhs, rcond=None)[0]


def setpoint_feedforward(plant, Kz, art):
    """Gain N_r with ũ = K_z ẑ + K_w ω̂ + N_r r tracking a constant r on y_s (notes, section 8).

    Solves [A − I, B; C_s, 0][x_r; u_r] = [0; r], z_r = x_r + Γ₁ u_r, and returns
    N_r = U_r − K_z (X_r + Γ₁ U_r) for the unit-reference maps X_r, U_r.

    Returns
    -------
    ndarray, m x p_s
    """
    n, m, ps = plant.n, plant.m, plant.ps
    M = np.block([[plant.A - np.eye(n), plant.B], [plant.Cs, np.zeros((ps, m))]])
    rhs = np.vstack([np.zeros((n, ps)), np.eye(ps)])
    sol, _, rank, _ = np.linalg.lstsq(M, rhs, rcond=None)
    if rank < n + min(m, ps) or not np.allclose(M @ sol, rhs, atol=1e-9):
        raise ModelError("reference: y_s cannot track a constant set-point with this (A, B, C_s)")
    Xr, Ur = sol[:n], sol[n:]
    return Ur - np.asarray(Kz) @ (Xr + art.Gamma1 @ Ur)
