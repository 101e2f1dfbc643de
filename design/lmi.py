"""Affine LMI problems built once with cvxpy Parameters (DPP) and re-solved with new data.

Every LMI of this package is written as F_j(x) = F_j0 + Σ_i x_i F_ji ≼ 0 in one vector of
unknowns x; the coefficient matrices are computed in numpy (:func:`affine_coefficients`) and
handed to cvxpy as Parameters, so changing the data (gains, σ's, β, coordinates, margins) costs
a solve, not a compile. Symmetric matrix unknowns are packed by :class:`SymPacking`.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np

__all__ = ["SymPacking", "affine_coefficients", "AffineLMIProblem", "SolveOutcome",
           "SOLVERS", "sym_sqrt"]

#: SDP solvers we support through cvxpy, by the name cvxpy uses.
SOLVERS = ("CVXOPT", "CLARABEL", "SCS")


def sym_sqrt(X, inverse=False):
    """X^{1/2} (or X^{−1/2}) of a symmetric positive definite matrix."""
    w, V = np.linalg.eigh(0.5 * (X + X.T))
    w = np.maximum(w, np.finfo(float).tiny)
    return (V * (w ** (-0.5 if inverse else 0.5))) @ V.T


class SymPacking:
    """Layout of named unknowns (symmetric or general matrices, scalars) in one vector.

    Parameters
    ----------
    entries : sequence of (name, shape, symmetric)

    Examples
    --------
    >>> pk = SymPacking([("X", (2, 2), True), ("rho", (1, 1), False)])
    >>> pk.size
    4
    >>> pk.unpack(np.array([1.0, 2.0, 3.0, 4.0]))["X"].tolist()
    [[1.0, 2.0], [2.0, 3.0]]
    """

    def __init__(self, entries):
        self.entries = []
        offset = 0
        for name, shape, sym in entries:
            count = shape[0] * (shape[0] + 1) // 2 if sym else shape[0] * shape[1]
            self.entries.append((name, tuple(shape), sym, offset, count))
            offset += count
        self.size = offset

    def unpack(self, x):
        out = {}
        for name, shape, sym, off, count in self.entries:
            v = x[off:off + count]
            if sym:
                M = np.zeros(shape)
                M[np.triu_indices(shape[0])] = v
                M = M + np.triu(M, 1).T
            else:
                M = v.reshape(shape)
            out[name] = M
        return out

    def pack(self, values):
        x = np.zeros(self.size)
        for name, shape, sym, off, count in self.entries:
            M = np.asarray(values[name], dtype=float).reshape(shape)
            x[off:off + count] = M[np.triu_indices(shape[0])] if sym else M.ravel()
        return x

    def slice(self, name):
        for n, _, _, off, count in self.entries:
            if n == name:
                return slice(off, off + count)
        raise KeyError(name)


def affine_coefficients(evaluate, size):
    """(F0, F) with evaluate(x) = F0 + Σ_i x_i F[i] for an affine matrix function.

    ``evaluate`` returns a list of square matrices (one per LMI block); the coefficients are
    exact differences because the function is affine (tests check it on random points).
    """
    base = evaluate(np.zeros(size))
    coeffs = [np.empty((b.size, size)) for b in base]
    for i in range(size):
        e = np.zeros(size)
        e[i] = 1.0
        for j, M in enumerate(evaluate(e)):
            coeffs[j][:, i] = (M - base[j]).ravel(order="F")
    return [b.ravel(order="F") for b in base], coeffs


@dataclass
class SolveOutcome:
    """What one solve returned: cvxpy status, the point (None unless solved), solver time."""

    status: str
    x: np.ndarray | None
    value: float | None
    solve_s: float
    wall_s: float


class AffineLMIProblem:
    """min cᵀx s.t. F_j0 + Σ_i x_i F_ji ≼ 0, j = 1..J, built once with Parameters (DPP).

    Parameters
    ----------
    size : int
        Number of unknowns.
    block_sizes : sequence of int
        Order of each LMI block.
    """

    def __init__(self, size, block_sizes):
        import cvxpy as cp
        self.size = size
        self.block_sizes = tuple(block_sizes)
        self.x = cp.Variable(size)
        self.c = cp.Parameter(size)
        self.F0 = [cp.Parameter(s * s) for s in self.block_sizes]
        self.F = [cp.Parameter((s * s, size)) for s in self.block_sizes]
        cons = [cp.reshape(F @ self.x + F0, (s, s), order="F") << 0
                for F, F0, s in zip(self.F, self.F0, self.block_sizes)]
        self.problem = cp.Problem(cp.Minimize(self.c @ self.x), cons)

    def solve(self, c, F0, F, solver, **options):
        """Solve with new data; solver errors become a status, never an exception."""
        import cvxpy as cp
        self.c.value = np.asarray(c, dtype=float)
        for par, val in zip(self.F0, F0):
            par.value = val
        for par, val in zip(self.F, F):
            par.value = val
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                # An inaccurate solve is reported through the status, not a warning.
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver=solver, **options)
        except (cp.error.SolverError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            # Solvers also fail by raising their own errors (SCS: "ScsWork allocation error").
            wall = time.perf_counter() - t0
            return SolveOutcome(f"solver_error: {str(exc).splitlines()[0]}", None, None, wall,
                                wall)
        wall = time.perf_counter() - t0
        stats = self.problem.solver_stats
        solve_s = stats.solve_time if stats and stats.solve_time is not None else wall
        status = self.problem.status
        x = self.x.value if status == "optimal" or status == "optimal_inaccurate" else None
        value = self.problem.value if x is not None else None
        return SolveOutcome(status, None if x is None else np.array(x), value, solve_s, wall)
