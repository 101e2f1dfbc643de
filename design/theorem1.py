"""Theorem 1: robust stability with decay rate β and H∞ level γ, LMIs (25)-(27), Remark 4.

For each SC delay d in [h_1^SC, h_2^SC] we solve, with the Lyapunov matrix X = P⁻¹ of
V = ξᵀ X ξ (Appendix C) and the multipliers of the uncertainty channels,

    Θ_d = M_dᵀ X M_d + Nᵀ W_ȳ N + N_sᵀ N_s − diag(β² X, W_w̄, ρ I_q) ≺ 0,
    M_d = [Ā_d, Ḡ_d, F̄],  N = [H̄, D̄, J̄],  N_s = [C̄_s, D̄_s, 0],

which is (73)-(74) before the Schur complement; (26) is the same inequality after a Schur
complement and the congruence (76), so both have the same solutions (docs/theory.md §9b; a
test checks it). W_w̄ = diag(S, Ω_u, Ω_y, I_n) and W_ȳ = diag(S, Ω_u, Ω_y, I_m) are the paper's
W_1⁻¹, W_2⁻¹ with the last blocks as corrected in docs/theory.md §2; the trigger weights are
Ω_u, Ω_y themselves (the paper's Ω̃⁻¹), and S is the multiplier of Δ_d (the paper's S̃⁻¹).
Remark 4: minimise ρ = γ².

Solving in practice (docs/theory.md §9b): the problem is first put in coordinates where the
nominal loop's Lyapunov matrix is I, solved, put in coordinates where that solution's X is I
(a congruence), and solved again, with margins relative to the scale of ρ. At the returned X
and multipliers ρ is then lowered to the smallest value for which every Θ_d is negative
definite with no margin (:func:`smallest_rho`, a Schur complement), and that point is
re-checked with a rounding allowance (:meth:`Theorem1Problem.certify`): the reported γ is the
one the re-check certifies. The verdict is ``feasible`` only then, ``infeasible`` only on the
solver's infeasibility certificate, and ``failed`` otherwise (a solver failure is never
"infeasible"); γ is None unless feasible.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import block_diag, solve_discrete_lyapunov

from etpc import checks

from .hinf import hinf_norm
from .interconnection import DesignError, channel_layout
from .lmi import SOLVERS, AffineLMIProblem, SymPacking, affine_coefficients, sym_sqrt

__all__ = ["Theorem1Result", "Theorem1Problem", "theorem1", "theta_matrices",
           "DEFAULT_SOLVER", "MULTIPLIER_NAMES", "VERDICTS", "smallest_rho"]

#: "auto" tries these in turn until one returns a verified point (docs/design.md): Clarabel was
#: the fastest on Examples 1 and 2 (benchmarks/bench_design.py), CVXOPT succeeds on some
#: problems where Clarabel stops at "optimal_inaccurate". SCS fails the no-margin re-check.
AUTO_ORDER = ("CLARABEL", "CVXOPT")
DEFAULT_SOLVER = "auto"
#: Solves per solver: the first in Lyapunov-scaled coordinates, then congruence re-solves.
MAX_SOLVES = 3
#: Name of the free multiplier of each channel (ν has the fixed multiplier I).
MULTIPLIER_NAMES = {"w_d": "S", "eta": "Omega_u", "rho": "Omega_y"}


#: Verdicts of :class:`Theorem1Result`: a solver failure is never reported as infeasible.
VERDICTS = ("feasible", "infeasible", "failed")


@dataclass
class Theorem1Result:
    """Outcome of Theorem 1 (Remark 4) for one gain set.

    Attributes
    ----------
    verdict : str
        ``feasible`` (a point passed the no-margin re-check), ``infeasible`` (the solver
        returned an infeasibility certificate) or ``failed`` (anything else: inaccurate
        statuses, solver errors, points that fail the re-check): not an answer.
    feasible : bool
        ``verdict == "feasible"``.
    gamma, rho : float or None
        Certified H∞ level: ρ = γ² is the smallest value for which every Θ_d is negative
        definite, with no margin, at the returned X and multipliers (:func:`smallest_rho`,
        re-checked); None unless feasible. ``solver_gamma`` is the solver's own √ρ.
    P : ndarray or None
        The paper's P (ξᵀP⁻¹ξ is the Lyapunov function); ``lyapunov`` is P⁻¹.
    Omega_u, Omega_y, S : ndarray or None
        Trigger weights of (9), (19) and the Δ_d multiplier (None for an inactive channel).
    status : str
        ``optimal``, a cvxpy status (``infeasible``, ``optimal_inaccurate``, ...), a solver
        error, or ``invalid: ...`` when the re-check failed.
    solve_s : float
        Time spent inside the solver (all solves); ``wall_s`` includes cvxpy's work.
    worst_eig : float or None
        Largest eigenvalue over every block (Θ_d, −X, −multipliers) of the certificate.
    certificate : dict or None
        The re-check at the returned point (:meth:`Theorem1Problem.certify`), in the
        coordinates of the solve that produced it: ``theta_max_eig`` (largest eigenvalue of
        each Θ_d, in delay order), ``tolerance`` (the rounding allowance each is below),
        ``lyapunov_min_eig``, ``multiplier_min_eig`` (per multiplier); and, for information,
        the same Θ_d and X eigenvalues in the original coordinates (``*_original``), where
        rounding is of order ε_mach ‖Θ_d‖.
    """

    verdict: str
    gamma: float | None
    rho: float | None
    P: np.ndarray | None
    lyapunov: np.ndarray | None
    Omega_u: np.ndarray | None
    Omega_y: np.ndarray | None
    S: np.ndarray | None
    status: str
    solver: str
    solve_s: float
    wall_s: float
    beta: float
    sigma_u: float
    sigma_y: float
    delays: tuple
    channels: tuple
    mu: float
    worst_eig: float | None = None
    solver_gamma: float | None = None
    certificate: dict | None = None
    solves: list = field(default_factory=list)

    @property
    def feasible(self):
        return self.verdict == "feasible"

    def as_dict(self):
        """JSON-ready summary (the keys of ``etpc design analyze --json``)."""
        mat = lambda M: None if M is None else np.asarray(M).tolist()  # noqa: E731
        return {"verdict": self.verdict, "feasible": self.feasible, "gamma": self.gamma,
                "rho": self.rho, "solver_gamma": self.solver_gamma,
                "beta": self.beta, "sigma_u": self.sigma_u, "sigma_y": self.sigma_y,
                "omega_u": mat(self.Omega_u), "omega_y": mat(self.Omega_y), "S": mat(self.S),
                "status": self.status, "solver": self.solver, "solves": list(self.solves),
                "solve_s": self.solve_s, "wall_s": self.wall_s, "worst_eig": self.worst_eig,
                "certificate": self.certificate, "sc_delays": list(self.delays),
                "channels": list(self.channels), "mu": self.mu, "P": mat(self.P)}


def _weights(layout, mults):
    """(W_w̄, W_ȳ): multiplier blocks on w̄ and ȳ for the active channels of ``layout``."""
    ww, wy = [], []
    for c in layout.channels:
        if c == "nu":
            ww.append(np.eye(layout.wbar_sizes[c]))
            wy.append(np.eye(layout.ybar_sizes[c]))
        else:
            M = mults[MULTIPLIER_NAMES[c]]
            ww.append(M)
            wy.append(M)
    empty = np.zeros((0, 0))
    return block_diag(empty, *ww), block_diag(empty, *wy)


def theta_matrices(blocks, dims, layout, X, mults, rho, beta, T=None):
    """Θ_d of the module docstring for every d, in coordinates ξ = T ξ' (X is then X')."""
    nx = dims["xi"]
    T = np.eye(nx) if T is None else T
    Tinv = np.linalg.inv(T)
    Ww, Wy = _weights(layout, mults)
    N = np.hstack([blocks["H"] @ T, blocks["D"], blocks["J"]])
    Ns = np.hstack([blocks["Cs"] @ T, blocks["Ds"], np.zeros((blocks["Cs"].shape[0],
                                                               blocks["J"].shape[1]))])
    const = N.T @ Wy @ N + Ns.T @ Ns - block_diag(beta ** 2 * X, Ww, rho * np.eye(dims["w"]))
    out = []
    for A, G in zip(blocks["A"], blocks["G"]):
        M = Tinv @ np.hstack([A @ T, G, blocks["F"]])
        out.append(M.T @ X @ M + const)
    return out


def smallest_rho(thetas: list, q: int) -> float:
    """Smallest ρ with every Θ_d(ρ) ≺ 0 when Θ_d(ρ) = thetas[d] − ρ diag(0, I_q) (Schur).

    Θ_d(ρ) ≺ 0 ⇔ Q_d ≺ 0 and ρ > λ_max(R_d − S_dᵀ Q_d⁻¹ S_d) for Θ_d(0) = [[Q, S], [Sᵀ, R]];
    ``inf`` when some Q_d is not negative definite (no ρ works at this X and multipliers).
    """
    worst = -np.inf
    for M in thetas:
        M = 0.5 * (M + M.T)
        Q, S, R = M[:-q, :-q], M[:-q, -q:], M[-q:, -q:]
        if np.linalg.eigvalsh(Q).max() >= 0:
            return float("inf")
        worst = max(worst, float(np.linalg.eigvalsh(R - S.T @ np.linalg.solve(Q, S)).max()))
    return worst


class Theorem1Problem:
    """Theorem 1 for one M_S structure and channel set, compiled once and re-solved (DPP).

    Parameters
    ----------
    structure : Lemma2Structure
    channels : tuple of str
        Active channels of the models it will be given.
    """

    def __init__(self, structure, channels):
        self.structure = structure
        self.channels = tuple(channels)
        self.dims = structure.dims()
        self.layout = channel_layout(structure.plant, self.channels)
        p = structure.plant
        msize = {"S": p.m, "Omega_u": p.m, "Omega_y": p.p}
        self.mult_names = [MULTIPLIER_NAMES[c] for c in self.channels if c != "nu"]
        entries = [("X", (self.dims["xi"],) * 2, True)]
        entries += [(name, (msize[name],) * 2, True) for name in self.mult_names]
        entries += [("rho", (1, 1), False)]
        self.packing = SymPacking(entries)
        nth = self.dims["xi"] + self.layout.n_wbar + self.dims["w"]
        self.block_sizes = [nth] * len(structure.delays) + [self.dims["xi"]] + \
            [msize[name] for name in self.mult_names]
        self.lmi = AffineLMIProblem(self.packing.size, self.block_sizes)
        self.objective = np.zeros(self.packing.size)
        self.objective[self.packing.slice("rho")] = 1.0

    def evaluate(self, blocks, beta, x, T=None):
        """Every LMI block at the packed point ``x`` (Θ_d ≺ 0, −X ≺ 0, −multipliers ≺ 0)."""
        v = self.packing.unpack(x)
        mats = theta_matrices(blocks, self.dims, self.layout, v["X"], v, float(v["rho"][0, 0]),
                              beta, T)
        return mats + [-v["X"]] + [-v[name] for name in self.mult_names]

    def check(self, blocks, beta, x, T=None):
        """Largest eigenvalue over every block at ``x``, in coordinates T (no margin)."""
        return max(float(np.linalg.eigvalsh(0.5 * (M + M.T)).max())
                   for M in self.evaluate(blocks, beta, x, T))

    def certify(self, blocks, beta, x, T):
        """``(x', certificate)``: ρ of ``x`` lowered to the smallest certified value.

        ``x`` is a solver point in the coordinates ξ = T ξ' of its solve (where X' is near I;
        a congruence, so definiteness is the same as in the original coordinates, and rounding
        is far smaller than there). At its X' and multipliers ρ is set to
        :func:`smallest_rho` × (1 + ε) for the smallest ε in 1e−10 … 1e−5 for which every
        Θ_d has all eigenvalues below −tol (tol = 64 ε_mach max_d ‖Θ_d‖, the rounding of the
        eigenvalues), with X' and the multipliers positive definite; None when none passes.
        ``x'`` is returned in the original coordinates.
        """
        v = self.packing.unpack(x)
        q = self.dims["w"]
        mults = [v[name] for name in self.mult_names]
        pos = [float(np.linalg.eigvalsh(0.5 * (M + M.T)).min()) for M in [v["X"]] + mults]
        if min(pos) <= 0:
            return None
        base = theta_matrices(blocks, self.dims, self.layout, v["X"], v, 0.0, beta, T)
        rho_min = smallest_rho(base, q)
        if not np.isfinite(rho_min):
            return None
        tol = 64 * np.finfo(float).eps * max(np.linalg.norm(M, 2) for M in base)
        wblock = np.zeros(base[0].shape[0])
        wblock[-q:] = 1.0
        for eps in 10.0 ** np.arange(-10, -4):
            rho = rho_min * (1 + eps) + eps * tol
            worst = [float(np.linalg.eigvalsh(0.5 * (M + M.T) - rho * np.diag(wblock)).max())
                     for M in base]
            if max(worst) < -tol:
                v["rho"] = np.array([[rho]])
                x_orig = self._original_point(self.packing.pack(v), T)
                orig = [float(np.linalg.eigvalsh(0.5 * (M + M.T)).max())
                        for M in self.evaluate(blocks, beta, x_orig)[:len(base)]]
                Xo = self.packing.unpack(x_orig)["X"]
                cert = {"theta_max_eig": worst, "tolerance": float(tol),
                        "lyapunov_min_eig": pos[0],
                        "multiplier_min_eig": dict(zip(self.mult_names, pos[1:])),
                        "rho_relative_slack": float(eps),
                        "theta_max_eig_original": orig,
                        "lyapunov_min_eig_original": float(np.linalg.eigvalsh(Xo).min())}
                return x_orig, cert
        return None

    def _solve_in(self, blocks, beta, T, margin, pd_margin, solver, options, rho_scale):
        F0, F = affine_coefficients(lambda x: self.evaluate(blocks, beta, x, T),
                                    self.packing.size)
        nth = len(self.structure.delays)
        for j, s in enumerate(self.block_sizes):
            # Θ_d scales with ρ (divide it by ρ̂ and every unknown, ρ included, by ρ̂: the same
            # LMI with y_s/√ρ̂), so its margin is relative to ρ̂; an absolute one inflates small γ.
            F0[j] = F0[j] + (margin * rho_scale if j < nth else pd_margin) * np.eye(s).ravel()
        return self.lmi.solve(self.objective, F0, F, solver, **options)

    def solve(self, model, beta, solver=DEFAULT_SOLVER, margin=1e-7, pd_margin=1e-7,
              options=None):
        """Remark 4 for ``model`` (an :class:`InterconnectedModel` with these channels).

        Parameters
        ----------
        model : InterconnectedModel
        beta : float
            Decay rate, 0 < β <= 1.
        solver : str
            ``"auto"`` (:data:`AUTO_ORDER`) or one of :data:`design.lmi.SOLVERS`.
        margin, pd_margin : float
            Relative strictness margins of the solves: Θ_d ≼ −margin·ρ̂·I with ρ̂ the scale of
            ρ (the squared H∞ norm of M_S's w → y_s channel, then the previous solve's ρ),
            and X, multipliers ≽ pd_margin·I, in the scaled coordinates of each solve (where
            X is near I). The reported γ does not carry them (:meth:`certify`).
        options : dict, optional
            Passed to the solver through cvxpy.

        Returns
        -------
        Theorem1Result
        """
        beta = checks.number(beta, "design.beta", 0, 1, lo_open=True, error=DesignError)
        if solver != "auto" and solver not in SOLVERS:
            raise ValueError(f"design.solver: expected auto or one of {', '.join(SOLVERS)}, "
                             f"got {solver!r}")
        if tuple(model.channels) != self.channels:
            raise ValueError("model channels differ from the compiled problem's")
        t0 = time.perf_counter()
        solves = []
        for name in AUTO_ORDER if solver == "auto" else (solver,):
            best = self._solve_with(model.blocks, beta, name, margin, pd_margin,
                                    dict(options or {}), solves)
            if best is not None or solves[-1].status == "infeasible":
                break
        return self._result(model, beta, name, solves, best, time.perf_counter() - t0)

    def _rho_scale(self, blocks):
        """Scale of ρ before any solve: ‖w → y_s‖∞² of M_S with w̄ = 0 (1 if unusable)."""
        A = blocks["A"][len(blocks["A"]) // 2]
        if np.max(np.abs(np.linalg.eigvals(A))) >= 1:
            return 1.0
        g = hinf_norm(A, blocks["F"], blocks["Cs"], tol=1e-6)
        return g ** 2 if g > 0 else 1.0

    def _solve_with(self, blocks, beta, solver, margin, pd_margin, options, solves):
        """Up to :data:`MAX_SOLVES` solves with congruences; the best certified point."""
        T = self._initial_coordinates(blocks["A"], beta)
        rho_scale = self._rho_scale(blocks)
        best = None
        for _ in range(MAX_SOLVES):
            out = self._solve_in(blocks, beta, T, margin, pd_margin, solver, options, rho_scale)
            solves.append(out)
            if out.x is None:
                break
            solver_rho = float(self.packing.unpack(out.x)["rho"][0, 0])
            cert = self.certify(blocks, beta, out.x, T) if out.status == "optimal" else None
            if cert is not None:
                rho = float(self.packing.unpack(cert[0])["rho"][0, 0])
                if best is None or rho < best[3]:
                    best = (cert[0], cert[1], solver_rho, rho)
            rho_scale = max(solver_rho, np.finfo(float).tiny)
            # Congruence: coordinates in which this solution's X is I (docs/theory.md §9b), only
            # from a point whose X is safely positive definite (SCS can return indefinite ones).
            Xp = self.packing.unpack(out.x)["X"]
            eig = np.linalg.eigvalsh(0.5 * (Xp + Xp.T))
            if eig.min() <= 0 or eig.max() > 1e12 * eig.min():
                break
            T = T @ sym_sqrt(Xp, inverse=True)
        return best

    def _initial_coordinates(self, A_list, beta):
        """T with Tᵀ X₀ T = I for the nominal Lyapunov matrix X₀ of the middle delay."""
        A = A_list[len(A_list) // 2] / beta
        if np.max(np.abs(np.linalg.eigvals(A))) >= 1:
            return np.eye(A.shape[0])
        X0 = solve_discrete_lyapunov(A.T, np.eye(A.shape[0]))
        return sym_sqrt(X0, inverse=True)

    def _original_point(self, x, T):
        """The packed point with X' mapped back: X = T⁻ᵀ X' T⁻¹."""
        v = self.packing.unpack(x)
        Tinv = np.linalg.inv(T)
        v["X"] = Tinv.T @ v["X"] @ Tinv
        return self.packing.pack(v)

    def _result(self, model, beta, solver, solves, best, wall):
        solve_s = float(sum(o.solve_s for o in solves))
        common = dict(solver=solver, solve_s=solve_s, wall_s=wall, beta=beta,
                      sigma_u=model.sigma_u, sigma_y=model.sigma_y,
                      delays=self.structure.delays, channels=self.channels,
                      mu=self.structure.mu, solves=[o.status for o in solves])
        if best is None:
            statuses = [o.status for o in solves]
            last = solves[-1]
            status = last.status
            if last.x is not None and status == "optimal":
                status = "invalid: the solver's point violates the LMIs without margin"
            # Only a solver's infeasibility certificate is an answer; all else is a failure.
            verdict = "infeasible" if "infeasible" in statuses else "failed"
            if verdict == "infeasible":
                status = "infeasible"
            return Theorem1Result(verdict, None, None, None, None, None, None, None, status,
                                  **common)
        x, cert, solver_rho, rho = best
        v = self.packing.unpack(x)
        worst = max(max(cert["theta_max_eig"]), -cert["lyapunov_min_eig"],
                    *(-e for e in cert["multiplier_min_eig"].values()))
        return Theorem1Result("feasible", float(np.sqrt(rho)), rho, np.linalg.inv(v["X"]),
                              v["X"], v.get("Omega_u"), v.get("Omega_y"), v.get("S"), "optimal",
                              worst_eig=float(worst), solver_gamma=float(np.sqrt(solver_rho)),
                              certificate=cert, **common)


def theorem1(model, beta, solver=DEFAULT_SOLVER, margin=1e-7, pd_margin=1e-7, options=None):
    """Solve Theorem 1 / Remark 4 for an :class:`InterconnectedModel` (compiles a problem).

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> from etpc.runner import plant_from, gains_from
    >>> from etpc.design.interconnection import interconnected_model
    >>> scn = load_scenario("example1")
    >>> ms = interconnected_model(plant_from(scn), gains_from(scn), (2, 2), (2, 2), 3e-4, 3e-5)
    >>> res = theorem1(ms, 0.996)
    >>> res.feasible, res.gamma > 0
    (True, True)
    """
    return Theorem1Problem(model.structure, model.channels).solve(model, beta, solver, margin,
                                                                  pd_margin, options)
