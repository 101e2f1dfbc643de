"""The CCL co-design algorithm of Section 5.1: gains K, ℒ, K_w and trigger thresholds.

Step (iii) solves the cone-complementarity linearisation of (29)-(31): Theorem 1's inequality
after a Schur complement, in which the gains enter linearly and the only non-convex couplings,
Q = P⁻¹ and X_y = Ω_y⁻¹, are relaxed by (30) and penalised by the linearised trace (31). In our
variables (Lyapunov matrix X, its relaxed inverse Y) the block for each SC delay d is

    [ −diag(β²X, W̃_w̄, ρI)     R_dᵀ            ]
    [  R_d              −diag(Y, W̃_ȳ, I)      ]  ≺ 0,   R_d = [M_d; N; N_s] diag(I, T_w̄, I)

with T_w̄ = diag(S̃, Ω̃_u, I, I) scaling the w_d and η columns (S̃ = S⁻¹, Ω̃_u = Ω_u⁻¹), so that
W̃_w̄ = diag(S̃, Ω̃_u, Ω_y, I_n) and W̃_ȳ = diag(S̃, Ω̃_u, X_y, I_m) are linear; this is (29)
written with the corrected blocks of M_S. With ``k_w = "steady_state"`` the CCL's K_w is tied
to K by the affine steady-state map of :func:`design.gains.steady_state_maps`, so every design
keeps steady-state rejection. Step (v) re-solves Theorem 1 with the gains found; only a design
that passes it is accepted, and the paper's mixed-P check (m₁, m₂) is recorded beside it. The
step (iii) problem is compiled once (DPP); every iteration passes new numbers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import block_diag

from etpc import checks
from etpc.model import Gains

from .gains import steady_state_maps
from .interconnection import (
    CHANNELS,
    DesignError,
    InterconnectedModel,
    channel_layout,
    interconnected_model,
    ms_blocks,
    restrict,
)
from .lmi import AffineLMIProblem, SymPacking, affine_coefficients, sym_sqrt
from .theorem1 import AUTO_ORDER, DEFAULT_SOLVER, MULTIPLIER_NAMES, Theorem1Problem, theta_matrices

__all__ = ["CCLSettings", "CCLResult", "ccl"]


@dataclass(frozen=True)
class CCLSettings:
    """Knobs of Section 5.1 (scenario keys ``design.ccl.*``; see :mod:`design.schema`)."""

    iterations: int = 20
    delta_sigma_u: float = 1e-3
    delta_sigma_y: float = 3e-4
    delta_beta: float = 0.0
    delta_gamma: float = -0.2
    divisor: float = 2.0
    m1: float = 0.5
    m2: float = 0.5
    k_w: str = "steady_state"
    min_step: float = 1e-3

    def checked(self):
        if int(self.iterations) < 1:
            raise DesignError(f"design.ccl.iterations: expected >= 1, got {self.iterations}")
        for name in ("delta_sigma_u", "delta_sigma_y", "delta_beta"):
            checks.sigma(getattr(self, name), f"design.ccl.{name}", error=DesignError)
        if not -1 < self.delta_gamma <= 0:
            raise DesignError(f"design.ccl.delta_gamma: expected a number in (-1, 0], got "
                              f"{self.delta_gamma}")
        if not self.divisor > 1:
            raise DesignError(f"design.ccl.divisor: expected > 1, got {self.divisor}")
        for name in ("m1", "m2"):
            if not 0 <= getattr(self, name) <= 1:
                raise DesignError(f"design.ccl.{name}: expected a number in [0, 1]")
        if self.k_w not in ("steady_state", "free"):
            raise DesignError("design.ccl.k_w: expected \"steady_state\" or \"free\"")
        return self


@dataclass
class CCLResult:
    """Best verified design and the history of every iteration.

    Attributes
    ----------
    verified : bool
        The returned design passed Theorem 1 (step v; the start design counts when no
        iteration was accepted).
    improved : bool
        At least one iteration was accepted.
    K, L, Kw : ndarray
    sigma_u, sigma_y, beta, gamma : float
    analysis : Theorem1Result
        Theorem 1 for the returned design.
    start : Theorem1Result
        Theorem 1 for the starting design (step ii).
    history : list of dict
        One entry per iteration: targets, step (iii) status, mixed check, step (v) status, γ.
    """

    verified: bool
    improved: bool
    K: np.ndarray
    L: np.ndarray
    Kw: np.ndarray
    sigma_u: float
    sigma_y: float
    beta: float
    gamma: float | None
    analysis: object
    start: object
    history: list = field(default_factory=list)
    seconds_per_iteration: list = field(default_factory=list)
    interrupted: bool = False

    def as_dict(self):
        out = {"verified": self.verified, "improved": self.improved,
               "K": self.K.tolist(), "L": self.L.tolist(), "k_w": self.Kw.tolist(),
               "sigma_u": self.sigma_u, "sigma_y": self.sigma_y, "beta": self.beta,
               "gamma": self.gamma, "start_gamma": self.start.gamma,
               "iterations": len(self.history), "history": self.history,
               "interrupted": self.interrupted,
               "seconds_per_iteration": self.seconds_per_iteration}
        a = self.analysis.as_dict()
        for key in ("feasible", "omega_u", "omega_y", "status", "solve_s"):
            out[key] = a[key]
        return out


class _CCLStep:
    """Step (iii) for one structure and channel set, compiled once (DPP)."""

    def __init__(self, structure, channels, tie_k_w):
        self.s = structure
        # K_w = U − K_z Z keeps the steady-state condition exactly (gains.steady_state_maps).
        self.k_w_maps = steady_state_maps(structure.plant, structure.art) if tie_k_w else None
        self.channels = channels
        p = structure.plant
        self.dims = structure.dims()
        nx = self.dims["xi"]
        msize = {"S": p.m, "Omega_u": p.m, "Omega_y": p.p}
        self.mults = [MULTIPLIER_NAMES[c] for c in channels if c != "nu"]
        entries = [("X", (nx, nx), True), ("Y", (nx, nx), True)]
        entries += [(name, (msize[name],) * 2, True) for name in self.mults]
        if "Omega_y" in self.mults:
            entries.append(("Xy", (p.p, p.p), True))
        entries += [("K", (p.m, p.n), False), ("L", (p.n + p.r, p.p), False)]
        if not tie_k_w:
            entries.append(("Kw", (p.m, p.q), False))
        self.packing = SymPacking(entries)
        self.layout = channel_layout(p, channels)
        big = 2 * nx + self.layout.n_wbar + self.layout.n_ybar + self.dims["w"] + self.dims["ys"]
        self.block_sizes = [big] * len(structure.delays) + [2 * nx]
        if "Omega_y" in self.mults:
            self.block_sizes.append(2 * p.p)
        self.block_sizes += [nx, nx] + [msize[n] for n in self.mults]
        if "Omega_y" in self.mults:
            self.block_sizes.append(p.p)
        self.lmi = AffineLMIProblem(self.packing.size, self.block_sizes)

    def evaluate(self, x, su, sy, beta, rho, T):
        """Every block of step (iii) at the packed point ``x``."""
        v = self.unpack(x)
        blocks = restrict(ms_blocks(self.s, v["K"], v["L"], v["Kw"], su, sy), self.s,
                          self.channels)
        dims, ch = self.dims, self.channels
        wsz, ysz = self.layout.wbar_sizes, self.layout.ybar_sizes
        scale, Ww, Wy = [], [], []
        for c in ch:
            if c == "nu":
                scale.append(np.eye(wsz[c]))
                Ww.append(np.eye(wsz[c]))
                Wy.append(np.eye(ysz[c]))
            elif c == "rho":
                scale.append(np.eye(wsz[c]))
                Ww.append(v["Omega_y"])
                Wy.append(v["Xy"])
            else:
                M = v[MULTIPLIER_NAMES[c]]   # S̃ or Ω̃_u: scales its column
                scale.append(M)
                Ww.append(M)
                Wy.append(M)
        Tw = block_diag(*scale)
        Tinv = np.linalg.inv(T)
        q, ps = dims["w"], dims["ys"]
        N = np.hstack([blocks["H"] @ T, blocks["D"] @ Tw, blocks["J"]])
        Ns = np.hstack([blocks["Cs"] @ T, blocks["Ds"] @ Tw, np.zeros((ps, q))])
        up = block_diag(beta ** 2 * v["X"], block_diag(*Ww), rho * np.eye(q))
        low_tail = block_diag(block_diag(*Wy), np.eye(ps))
        out = []
        for A, G in zip(blocks["A"], blocks["G"]):
            M = Tinv @ np.hstack([A @ T, G @ Tw, blocks["F"]])
            R = np.vstack([M, N, Ns])
            low = block_diag(v["Y"], low_tail)
            out.append(np.block([[-up, R.T], [R, -low]]))
        nx = dims["xi"]
        out.append(-np.block([[v["X"], np.eye(nx)], [np.eye(nx), v["Y"]]]))
        if "Omega_y" in self.mults:
            pp = v["Xy"].shape[0]
            out.append(-np.block([[v["Omega_y"], np.eye(pp)], [np.eye(pp), v["Xy"]]]))
        out += [-v["X"], -v["Y"]] + [-v[n] for n in self.mults]
        if "Omega_y" in self.mults:
            out.append(-v["Xy"])
        return out

    def solve(self, lin, su, sy, beta, rho, T, margin, pd_margin, solver):
        """min tr(X_q Y + Y_q X + Ω_y,q X_y + X_y,q Ω_y) (31) s.t. the blocks, at ``lin``."""
        F0, F = affine_coefficients(lambda x: self.evaluate(x, su, sy, beta, rho, T),
                                    self.packing.size)
        nth = len(self.s.delays)
        for j, size in enumerate(self.block_sizes):
            if j < nth:
                F0[j] = F0[j] + margin * np.eye(size).ravel()
            elif j >= nth + 1 + ("Omega_y" in self.mults):
                F0[j] = F0[j] + pd_margin * np.eye(size).ravel()
        c = np.zeros(self.packing.size)
        for var, partner in (("X", "Y"), ("Y", "X"), ("Omega_y", "Xy"), ("Xy", "Omega_y")):
            if partner in lin:
                c += self._trace_weights(var, lin[partner])
        for name in AUTO_ORDER if solver == "auto" else (solver,):
            out = self.lmi.solve(c, F0, F, name)
            if out.status in ("optimal", "infeasible"):
                break
        return out

    def unpack(self, x):
        v = self.packing.unpack(x)
        if self.k_w_maps is not None:
            Z, U = self.k_w_maps
            v["Kw"] = U - self.s.art.k_z(v["K"]) @ Z
        return v

    def _trace_weights(self, name, A):
        """c with c·x = tr(A B) for the packed symmetric unknown B = ``name``."""
        c = np.zeros(self.packing.size)
        for n, shape, _, off, count in self.packing.entries:
            if n == name:
                iu = np.triu_indices(shape[0])
                c[off:off + count] = np.where(iu[0] == iu[1], 1.0, 2.0) * A[iu]
        return c


def _model(structure, channels, K, L, Kw, su, sy):
    blocks = restrict(ms_blocks(structure, K, L, Kw, su, sy), structure, channels)
    return InterconnectedModel(structure, np.asarray(K), np.asarray(L), np.asarray(Kw), su, sy,
                               channels, blocks)


def ccl(plant, gains, sc_bounds, ca_bounds, sigma_u, sigma_y, beta, settings=CCLSettings(),
        solver=DEFAULT_SOLVER, margin=1e-7, pd_margin=1e-7, progress=None):
    """Run the CCL algorithm of Section 5.1 from the starting design (step i).

    Parameters
    ----------
    plant : etpc.model.Plant
    gains : etpc.model.Gains
        Starting K, ℒ (Assumption 5) and K_w (None: steady-state).
    sc_bounds, ca_bounds : (int, int)
    sigma_u, sigma_y, beta : float
        Starting thresholds and decay rate (step ii).
    settings : CCLSettings
    solver : str
    margin, pd_margin : float
        Strictness margins of both problems.
    progress : callable, optional
        Called with each history entry.

    Returns
    -------
    CCLResult
    """
    settings = settings.checked()
    beta = checks.number(beta, "design.beta", 0, 1, lo_open=True, error=DesignError)
    start_model = interconnected_model(plant, gains, sc_bounds, ca_bounds, sigma_u, sigma_y)
    structure = start_model.structure
    su, sy = start_model.sigma_u, start_model.sigma_y
    on = {"w_d": structure.tau_ca > 0, "eta": su > 0 or settings.delta_sigma_u > 0,
          "rho": sy > 0 or settings.delta_sigma_y > 0, "nu": structure.mu > 0}
    channels = tuple(c for c in CHANNELS if on[c])
    K, L, Kw = start_model.K, start_model.L, start_model.Kw
    analysis = Theorem1Problem(structure, channels)
    step = _CCLStep(structure, channels, settings.k_w == "steady_state")
    def build(K, L, Kw, su, sy):
        return _model(structure, channels, K, L, Kw, su, sy)

    start = analysis.solve(build(K, L, Kw, su, sy), beta, solver, margin, pd_margin)
    result = CCLResult(start.feasible, False, K, L, Kw, su, sy, beta, start.gamma, start, start)
    if not start.feasible:
        return result
    state = {"K": K, "L": L, "Kw": Kw, "sigma_u": su, "sigma_y": sy, "beta": beta,
             "analysis": start}
    deltas = np.array([settings.delta_sigma_u, settings.delta_sigma_y, settings.delta_beta,
                       settings.delta_gamma])
    initial = np.abs(deltas)
    try:
        for it in range(settings.iterations):
            if not np.any(initial) or np.all(np.abs(deltas) <= settings.min_step * initial):
                break
            t0 = time.perf_counter()
            entry = _iteration(it + 1, state, deltas, plant, analysis, step, build, settings,
                               solver, margin, pd_margin)
            if not entry["accepted"]:
                deltas = deltas / settings.divisor   # steps (iv)-(v)
            entry["seconds"] = time.perf_counter() - t0
            result.history.append(entry)
            result.seconds_per_iteration.append(entry["seconds"])
            if progress:
                progress(entry)
    except KeyboardInterrupt:
        # Keep what was verified so far; the caller still gets (and can write) it.
        result.interrupted = True
    current = state["analysis"]
    return CCLResult(True, current is not start, state["K"], state["L"], state["Kw"],
                     state["sigma_u"], state["sigma_y"], state["beta"], current.gamma, current,
                     start, result.history, result.seconds_per_iteration, result.interrupted)


def _iteration(number, state, deltas, plant, analysis, step, build, settings, solver, margin,
               pd_margin):
    """Steps (iii)-(v) once; updates ``state`` when the design is verified and accepted."""
    current = state["analysis"]
    tsu, tsy = state["sigma_u"] + deltas[0], state["sigma_y"] + deltas[1]
    # The γ step is relative (design.schema): the target stays positive at any scale.
    tbeta, tgamma = state["beta"] - deltas[2], current.gamma * (1 + deltas[3])
    entry = {"iteration": number, "sigma_u": float(tsu), "sigma_y": float(tsy),
             "beta": float(tbeta), "gamma_target": float(tgamma), "accepted": False}
    if not 0 < tbeta <= 1:
        entry["ccl_status"] = "skipped: target out of range"
        return entry
    # Coordinates in which the current verified Lyapunov matrix is I (docs/theory.md §9b).
    T = sym_sqrt(current.lyapunov, inverse=True)
    lin = {"X": np.eye(len(T)), "Y": np.eye(len(T))}
    if current.Omega_y is not None and "Omega_y" in step.mults:
        lin |= {"Omega_y": current.Omega_y, "Xy": np.linalg.inv(current.Omega_y)}
    out = step.solve(lin, tsu, tsy, tbeta, tgamma ** 2, T, margin, pd_margin, solver)
    entry["ccl_status"] = out.status
    if out.status != "optimal":
        return entry
    v = step.unpack(out.x)
    entry["mixed_check"] = _mixed_check(analysis, step, v, T, tsu, tsy, tbeta, tgamma ** 2,
                                        settings)
    try:
        Gains(v["K"], v["L"], v["Kw"]).checked(plant)
    except ValueError as exc:  # non-Schur gains are not a design
        entry["verify_status"] = f"rejected: {exc}"
        return entry
    res = analysis.solve(build(v["K"], v["L"], v["Kw"], tsu, tsy), tbeta, solver, margin,
                         pd_margin)
    entry["verify_status"] = res.status
    entry["gamma"] = res.gamma
    if res.feasible and res.gamma <= tgamma * (1 + 1e-6):
        entry["accepted"] = True
        state.update(K=v["K"], L=v["L"], Kw=v["Kw"], sigma_u=tsu, sigma_y=tsy, beta=tbeta,
                     analysis=res)
    return entry


def _mixed_check(analysis, step, v, T, su, sy, beta, rho, settings):
    """Step (v) as printed: (25) at P = m₁P* + (1 − m₁)Q*⁻¹, Ω_y = m₂Ω_y* + (1 − m₂)X_y*⁻¹."""
    Tinv = np.linalg.inv(T)
    X = settings.m1 * v["X"] + (1 - settings.m1) * np.linalg.inv(v["Y"])
    X = Tinv.T @ X @ Tinv
    channels = step.channels
    mults = {}
    for c in channels:
        if c == "rho":
            mults["Omega_y"] = settings.m2 * v["Omega_y"] + (1 - settings.m2) * \
                np.linalg.inv(v["Xy"])
        elif c != "nu":
            name = MULTIPLIER_NAMES[c]
            mults[name] = np.linalg.inv(v[name])
    model = _model(step.s, channels, v["K"], v["L"], v["Kw"], su, sy)
    mats = theta_matrices(model.blocks, analysis.dims, analysis.layout, X, mults, rho, beta)
    return bool(max(np.linalg.eigvalsh(M).max() for M in mats) < 0)
