"""Steady-state gains: K_w for step-disturbance rejection and set-point feed-forward.

Both come from the steady state of the Artstein-reduced loop (docs/theory.md, sections 5 and 8)
and are shared by every controller kind: the no-compensation scheme of Remark 2 is the same
formula with h_1 = h_2 = 0, where K_z = K, B̃ = B and Γ₁ = 0.

K_w is computed from one joint linear system per ω column (:func:`k_w_solution`), never
through the closed-loop resolvent (I − A − B̃K_z)⁻¹: on lightly damped or unstable plants that
resolvent has condition numbers near 1e11 and the difference of two large products it feeds
loses most digits. The joint system is equilibrated, its condition number is reported, and a
system singular to working precision is refused.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .model import ModelError

__all__ = ["KwSolution", "k_w_solution", "checked_k_w", "steady_state_maps", "k_w_steady_state",
           "setpoint_feedforward",
           "KW_WARN_CONDITION", "KW_REFUSE_CONDITION", "KwConditionWarning"]

#: Above this (equilibrated, 2-norm) condition number K_w is reported as ill-conditioned:
#: it loses about log10(cond) of its 16 digits and the y_s steady state is fragile.
KW_WARN_CONDITION = 1e6
#: Singular to working precision: fewer than 6 correct digits would remain (cond·ε > 1e−6).
KW_REFUSE_CONDITION = 1e-6 / np.finfo(float).eps


class KwConditionWarning(UserWarning):
    """The steady-state system for K_w is ill-conditioned (but not singular)."""


@dataclass(frozen=True)
class KwSolution:
    """K_w and how reliable it is.

    Attributes
    ----------
    k_w : ndarray, m x q
    condition : float
        2-norm condition number of the equilibrated joint system.
    least_squares : bool
        True when m ≠ p_s: the minimum-norm (m > p_s, exact) or least-squares (m < p_s, on
        request) K_w.
    residual : float
        ‖C_s x_∞‖ per unit ω of the computed solution relative to the uncompensated one, worst
        ω column (0: exact rejection; > 0 only for least squares with m < p_s).
    """

    k_w: np.ndarray
    condition: float
    least_squares: bool
    residual: float

    @property
    def ill_conditioned(self) -> bool:
        return self.condition > KW_WARN_CONDITION


def _equilibrate(M, sweeps=8):
    """Diagonal r, c with diag(r) M diag(c) having rows and columns of unit ∞-norm (Ruiz)."""
    r, c = np.ones(M.shape[0]), np.ones(M.shape[1])
    S = np.abs(M)
    for _ in range(sweeps):
        rs = np.sqrt(np.max(S * c[None, :] * r[:, None], axis=1))
        cs = np.sqrt(np.max(S * c[None, :] * r[:, None], axis=0))
        rs[rs == 0] = 1.0
        cs[cs == 0] = 1.0
        r, c = r / rs, c / cs
    # Powers of two: scaling is then exact and changes no digit of the data.
    return 2.0 ** np.round(np.log2(r)), 2.0 ** np.round(np.log2(c))


def steady_state_maps(plant, art, least_squares: bool = False
                      ) -> tuple[np.ndarray, np.ndarray, float]:
    """(Z, U, condition) with z_∞ = Z ω, u_∞ = U ω for every K: the joint steady-state solve.

    The steady state per unit ω, (I − A) z − B̃ u = F ω and C_s (z − Γ₁ u) = 0, is one
    (n + p_s) x (n + m) linear system per ω column that does not involve K; then
    u = K_z z + K_w ω gives K_w = U − K_z Z, affine in K (what lets the CCL keep K_w on its
    steady-state value). Solved after a power-of-two row/column equilibration, with one step of
    iterative refinement; ``condition`` is the equilibrated 2-norm condition number. When
    m ≠ p_s the system is rectangular: its dynamics rows are met exactly and the C_s rows in
    least squares (minimum norm when m > p_s, where they are met exactly too).

    Raises
    ------
    ModelError
        As :func:`k_w_solution`.
    """
    if not np.allclose(plant.Cw @ (plant.Aw - np.eye(plant.r)), 0):
        raise ModelError(
            "controller.k_w: 'auto' needs a step-type exosystem (C_w (A_w − I) = 0); give K_w"
        )
    n, m, ps = plant.n, plant.m, plant.ps
    M = np.block([[np.eye(n) - plant.A, -art.B_tilde], [plant.Cs, -plant.Cs @ art.Gamma1]])
    rhs = np.vstack([plant.F, np.zeros((ps, plant.q))])
    r, c = _equilibrate(M)
    Ms, rs = M * r[:, None] * c[None, :], rhs * r[:, None]
    if m < ps and not least_squares:
        raise ModelError(
            f"controller.k_w: 'auto' cannot hold p_s = {ps} regulated outputs at 0 with m = {m} "
            "inputs (no exact steady state); give controller.k_w, or ask for the "
            "least-squares K_w explicitly")
    # 2-norm condition (σ_max/σ_min, also for the rectangular least-squares system).
    cond = float(np.linalg.cond(Ms))
    if not np.isfinite(cond) or cond > KW_REFUSE_CONDITION:
        raise ModelError(
            f"controller.k_w: the steady-state system is singular to working precision "
            f"(condition number {cond:.3g} > {KW_REFUSE_CONDITION:.3g}): y_s cannot be held "
            "at 0 against a step ω with this (A, B, C_s, h^CA); give controller.k_w or "
            "change C_s / the CA bounds")
    if m != ps:
        # Dynamics rows exactly, the C_s rows in least squares (minimum norm when m > p_s):
        # [z; u] = p + N c over the null space N of the dynamics rows.
        # Unscaled: the least-squares objective is |C_s x_∞| in the user's units of y_s.
        from scipy.linalg import null_space
        E, G = M[:n], M[n:]
        part = np.linalg.lstsq(E, rhs[:n], rcond=None)[0]
        N = null_space(E)
        sol = part + N @ np.linalg.lstsq(G @ N, rhs[n:] - G @ part, rcond=None)[0]
        return sol[:n], sol[n:], cond
    sol = np.linalg.solve(Ms, rs)
    sol = sol + np.linalg.solve(Ms, rs - Ms @ sol)   # one step of iterative refinement
    sol = sol * c[:, None]
    return sol[:n], sol[n:], cond


def k_w_solution(plant, Kz, art, least_squares: bool = False) -> KwSolution:
    """K_w that nulls the steady-state effect of a constant ω on y_s, with its condition.

    In steady state, with the ESO converged and w_d = 0, z = A z + B̃ u + F ω,
    u = K_z z + K_w ω, x = z − Γ₁ u, and C_s x = 0 is required (docs/theory.md, section 5).
    (z, u) come from the joint solve of :func:`steady_state_maps`, K_w = U − K_z Z.

    Parameters
    ----------
    plant : Plant
        Its exosystem must describe constant ω (checked as ``C_w (A_w − I) = 0``).
    Kz : array_like, m x n
        K_z of (11) (K itself for Remark 2); the loop A + B̃K_z is assumed Schur.
    art : Artstein
        Artstein matrices for the CA bounds (h_1 = h_2 = 0 for Remark 2).
    least_squares : bool
        With m < p_s no K_w rejects the step on every regulated output: by default that is an
        error; True returns the least-squares K_w (``KwSolution.least_squares``, and the
        ``residual`` it leaves). With m > p_s the steady state leaves a family of exact
        solutions; the minimum-norm one is returned, flagged ``least_squares`` (residual 0),
        and :func:`k_w_steady_state` warns, whatever this flag.

    Returns
    -------
    KwSolution

    Raises
    ------
    ModelError
        Not a step-type exosystem; m < p_s without ``least_squares``; a system singular to
        working precision (condition > :data:`KW_REFUSE_CONDITION`).

    Examples
    --------
    >>> from etpc.model import Plant
    >>> from etpc.artstein import artstein
    >>> p = Plant(A=[[1.0101, 0.06], [0, 0.99]], B=[0.1035, 0.0995], F=[0.1035, 0.0995],
    ...           C=[[1, 1]], Cs=[[0, 1]], Ts=0.1)
    >>> a = artstein(p.A, p.B, 2, 2)
    >>> s = k_w_solution(p, a.k_z([[-0.2951, -0.4439]]), a)
    >>> round(float(s.k_w[0, 0]), 4), s.condition < 1e3
    (-1.1511, True)
    """
    Kz = np.asarray(Kz, dtype=float)
    Z, U, cond = steady_state_maps(plant, art, least_squares)
    k_w = U - Kz @ Z
    residual = 0.0
    if plant.m != plant.ps:
        free = _closed_loop_ys(plant, Kz, art, np.zeros_like(k_w))
        res = np.linalg.norm(_closed_loop_ys(plant, Kz, art, k_w), axis=0)
        residual = float(np.max(res / np.maximum(np.linalg.norm(free, axis=0), 1e-300)))
    return KwSolution(k_w, cond, plant.m != plant.ps, residual)


def _closed_loop_ys(plant, Kz, art, k_w):
    """C_s x_∞ per unit ω of the loop with this K_w (only to report a least-squares residual)."""
    M = np.eye(plant.n) - plant.A - art.B_tilde @ Kz
    z = np.linalg.solve(M, plant.F + art.B_tilde @ k_w)
    return plant.Cs @ (z - art.Gamma1 @ (Kz @ z + k_w))


def checked_k_w(plant, Kz, art, least_squares: bool = False) -> KwSolution:
    """:func:`k_w_solution`, warning (:class:`KwConditionWarning`) when it is ill-conditioned
    or not the unique steady state; the controller reports its ``condition`` in the summary
    (``k_w_condition``)."""
    sol = k_w_solution(plant, Kz, art, least_squares)
    if sol.ill_conditioned:
        warnings.warn(f"controller.k_w: the steady-state system is ill-conditioned (condition "
                      f"number {sol.condition:.3g}); K_w carries about "
                      f"{max(0, 16 - int(np.log10(sol.condition)))} correct digits",
                      KwConditionWarning, stacklevel=3)
    if sol.least_squares:
        kind = "minimum-norm (not unique)" if plant.m > plant.ps else "least-squares"
        warnings.warn(f"controller.k_w: {kind} K_w (m = {plant.m}, p_s = {plant.ps}), "
                      f"relative steady-state residual {sol.residual:.3g}", KwConditionWarning,
                      stacklevel=3)
    return sol


def k_w_steady_state(plant, Kz, art, least_squares: bool = False) -> np.ndarray:
    """K_w of :func:`checked_k_w` (which warns when it is ill-conditioned).

    Parameters
    ----------
    plant, Kz, art, least_squares
        As in :func:`k_w_solution`.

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
    return checked_k_w(plant, Kz, art, least_squares).k_w


def setpoint_feedforward(plant, Kz, art):
    """Gain N_r with ũ = K_z ẑ + K_w ω̂ + N_r r tracking a constant r on y_s (docs/theory.md, 8).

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
