"""Plant, exosystem and controller gains of the networked control system.

This module holds the objects every other part of the toolkit is built on:

* :class:`Plant` -- the discrete LTI plant (1) ``x+ = A x + B u + F w``, ``y = C x``,
  ``y_s = C_s x`` sampled every ``dt`` seconds (``Ts`` in scenarios), with the exosystem (3)
  ``chi+ = A_w chi``, ``omega = C_w chi`` of Assumption 4, and the augmented pair (4)
  ``(𝒜, 𝒞)`` used by the ESO.
* :class:`Gains` -- the gains ``K`` (state feedback), ``L`` (ESO gain ℒ) and ``K_w``
  (disturbance feed-forward) of (10), (14), with the check of Assumption 5.

Matrices are accepted as nested lists, numpy arrays or, for SISO plants, scalars;
:meth:`Plant.from_statespace` takes a python-control or scipy state-space system.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import checks

__all__ = ["Plant", "Gains", "as_matrix", "spectral_radius", "ModelError"]


class ModelError(ValueError):
    """A plant or gain that cannot be used, with the name of the offending field."""


def as_matrix(value: Any, name: str, rows: int | None = None,
              cols: int | None = None) -> np.ndarray:
    """:func:`etpc.checks.matrix` raising :class:`ModelError`: a finite 2-D float array.

    Examples
    --------
    >>> as_matrix([[1, 0]], "Cs", cols=3)
    Traceback (most recent call last):
    ...
    etpc.model.ModelError: Cs: expected shape *x3, got 1x2
    """
    return checks.matrix(value, name, rows, cols, error=ModelError)


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def spectral_radius(M: np.ndarray) -> float:
    """Largest eigenvalue modulus of the square matrix ``M``."""
    return float(np.max(np.abs(np.linalg.eigvals(M)))) if M.size else 0.0


def _short(arr: np.ndarray) -> str:
    return np.array2string(arr, separator=", ", max_line_width=10**6,
                           formatter={"float_kind": lambda v: f"{v:.6g}"}).replace("\n", "")


@dataclass(frozen=True, eq=False, init=False)
class Plant:
    """Discrete LTI plant (1) with the exosystem (3) of Assumption 4.

    Parameters
    ----------
    A, B, F, C, Cs : array_like
        System matrices of (1): ``A`` n x n, ``B`` n x m, ``F`` n x q, ``C`` p x n, ``Cs`` p_s x n.
        ``F`` defaults to ``B`` (input disturbance) and ``Cs`` to ``C``; ``C`` is required.
    dt : float
        Sampling period in seconds (Assumption 1), named as in python-control. ``Ts`` (the
        scenario key ``plant.Ts``) is accepted as a keyword alias and readable as ``plant.Ts``.
    Aw, Cw : array_like, optional
        Exosystem (3): ``Aw`` r x r with spectral radius <= 1, ``Cw`` q x r. Default: a
        step-type disturbance, ``Aw = I_q``, ``Cw = I_q``.

    Raises
    ------
    ModelError
        On a shape mismatch, a non-finite entry, a singular ``A`` (the predictor (11)-(17)
        needs A^-1), a singular ``Aw`` (the ESO needs 𝒜^-d) or ``rho(Aw) > 1``.

    See Also
    --------
    Plant.from_statespace : from a python-control or scipy state-space system.

    Examples
    --------
    >>> p = Plant(A=[[1, 0.01], [0, 1]], B=[0, 0.001], C=[[1, 0]], dt=0.01)
    >>> p.n, p.m, p.q, p.p, p.r, p.Ts
    (2, 1, 1, 1, 1, 0.01)
    >>> p
    Plant(A=[[1, 0.01], [0, 1]], B=[[0], [0.001]], F=[[0], [0.001]], C=[[1, 0]], Cs=[[1, 0]], \
dt=0.01, Aw=[[1]], Cw=[[1]])
    """

    A: np.ndarray
    B: np.ndarray
    F: np.ndarray
    C: np.ndarray
    Cs: np.ndarray
    dt: float
    Aw: np.ndarray
    Cw: np.ndarray

    def __init__(self, A: ArrayLike, B: ArrayLike, F: ArrayLike | None = None,
                 C: ArrayLike | None = None, Cs: ArrayLike | None = None,
                 dt: float | None = None, Aw: ArrayLike | None = None,
                 Cw: ArrayLike | None = None, *, Ts: float | None = None) -> None:
        if C is None:
            raise ModelError("C: required (the measured output y = C x of (1))")
        if dt is None and Ts is None:
            raise ModelError("dt: required (the sampling period, s; Ts is an alias)")
        if dt is not None and Ts is not None and dt != Ts:
            raise ModelError(f"dt: given twice with different values (dt={dt!r}, Ts={Ts!r})")
        A = as_matrix(A, "A")
        n = A.shape[0]
        if A.shape[1] != n:
            raise ModelError(f"A: expected a square matrix, got {A.shape[0]}x{A.shape[1]}")
        B = as_matrix(B, "B", rows=n)
        F = B.copy() if F is None else as_matrix(F, "F", rows=n)
        C = as_matrix(C, "C", cols=n)
        Cs = C.copy() if Cs is None else as_matrix(Cs, "Cs", cols=n)
        q = F.shape[1]
        Aw = np.eye(q) if Aw is None else as_matrix(Aw, "Aw")
        r = Aw.shape[0]
        if Aw.shape[1] != r:
            raise ModelError(f"Aw: expected a square matrix, got {Aw.shape[0]}x{Aw.shape[1]}")
        Cw = np.eye(q) if Cw is None else as_matrix(Cw, "Cw", rows=q, cols=r)
        dt = checks.number(dt if dt is not None else Ts, "dt" if dt is not None else "Ts", 0.0,
                           lo_open=True, error=ModelError)
        if np.linalg.cond(A) > 1e12:
            raise ModelError(
                "A: must be invertible; the predictor (11)-(17) uses A^-1 "
                f"(condition number {np.linalg.cond(A):.3g})"
            )
        if np.linalg.cond(Aw) > 1e12:
            raise ModelError("Aw: must be invertible; the gain-scheduled ESO (16) uses 𝒜^-d")
        if spectral_radius(Aw) > 1 + 1e-9:
            raise ModelError(
                f"Aw: spectral radius must be <= 1 (Assumption 4), got {spectral_radius(Aw):.6g}"
            )
        for key, val in dict(A=A, B=B, F=F, C=C, Cs=Cs, Aw=Aw, Cw=Cw).items():
            object.__setattr__(self, key, _frozen(val))
        object.__setattr__(self, "dt", dt)

    @classmethod
    def from_statespace(cls, sys: Any, F: ArrayLike | None = None, Cs: ArrayLike | None = None,
                        Aw: ArrayLike | None = None, Cw: ArrayLike | None = None,
                        dt: float | None = None) -> Plant:
        """The plant (1) of a discrete-time state-space system.

        Duck-typed: ``sys`` needs attributes ``A``, ``B``, ``C``, ``D`` and ``dt``, as
        python-control's ``StateSpace`` and scipy's ``signal.StateSpace``/``dlti`` have, so
        neither package is a dependency of etpc.

        Parameters
        ----------
        sys : state-space system
            Discrete time, ``D = 0`` (the loop measures y = C x).
        F, Cs, Aw, Cw : array_like, optional
            As in :class:`Plant`; ``sys`` has no disturbance input or exosystem.
        dt : float, optional
            Sampling period when ``sys.dt`` is ``True`` (discrete, period unspecified);
            otherwise it must equal ``sys.dt`` if given.

        Raises
        ------
        ModelError
            ``sys`` is continuous-time (``dt`` 0 or None), discrete with no period and no
            ``dt`` given, has a nonzero ``D``, or lacks the attributes.

        Examples
        --------
        >>> from types import SimpleNamespace
        >>> sys = SimpleNamespace(A=[[1, 0.01], [0, 1]], B=[[0], [0.001]], C=[[1, 0]], D=0,
        ...                       dt=0.01)
        >>> Plant.from_statespace(sys).dt
        0.01
        >>> Plant.from_statespace(SimpleNamespace(**{**vars(sys), "dt": 0}))
        Traceback (most recent call last):
        ...
        etpc.model.ModelError: sys.dt: 0 is a continuous-time system; etpc needs a discrete-time \
plant: discretise it first (control.c2d or scipy.signal.cont2discrete)
        """
        try:
            A, B, C, D, sys_dt = sys.A, sys.B, sys.C, sys.D, sys.dt
        except AttributeError:
            raise ModelError(f"sys: expected a state-space system with A, B, C, D and dt "
                             f"(python-control StateSpace, scipy.signal dlti), got "
                             f"{type(sys).__name__}") from None
        if sys_dt is None or (sys_dt is not True and not sys_dt):
            raise ModelError(f"sys.dt: {sys_dt!r} is a continuous-time system; etpc needs a "
                             "discrete-time plant: discretise it first (control.c2d or "
                             "scipy.signal.cont2discrete)")
        if sys_dt is True:
            if dt is None:
                raise ModelError("dt: sys is discrete-time with an unspecified period "
                                 "(sys.dt = True); pass the sampling period as dt")
        elif dt is not None and dt != sys_dt:
            raise ModelError(f"dt: {dt!r} differs from sys.dt = {sys_dt!r}")
        else:
            dt = sys_dt
        D = as_matrix(D, "sys.D")
        if np.any(D != 0):
            raise ModelError("sys.D: must be zero; the plant (1) has no feedthrough (y = C x)")
        return cls(A=A, B=B, F=F, C=C, Cs=Cs, dt=dt, Aw=Aw, Cw=Cw)

    def __repr__(self) -> str:
        mats = ", ".join(f"{k}={_short(getattr(self, k))}" for k in ("A", "B", "F", "C", "Cs"))
        return f"Plant({mats}, dt={self.dt!r}, Aw={_short(self.Aw)}, Cw={_short(self.Cw)})"

    @property
    def Ts(self) -> float:
        """Alias of :attr:`dt`, the sampling period in seconds (scenario key ``plant.Ts``)."""
        return self.dt

    @property
    def n(self) -> int:
        """State dimension."""
        return int(self.A.shape[0])

    @property
    def m(self) -> int:
        """Input dimension."""
        return int(self.B.shape[1])

    @property
    def q(self) -> int:
        """Disturbance dimension."""
        return int(self.F.shape[1])

    @property
    def p(self) -> int:
        """Measured-output dimension."""
        return int(self.C.shape[0])

    @property
    def ps(self) -> int:
        """Controlled-output dimension."""
        return int(self.Cs.shape[0])

    @property
    def r(self) -> int:
        """Exosystem dimension."""
        return int(self.Aw.shape[0])

    @cached_property
    def A_aug(self) -> np.ndarray:
        """𝒜 = [[A, F C_w], [0, A_w]] of (4), size n + r."""
        n, r = self.n, self.r
        top = np.hstack([self.A, self.F @ self.Cw])
        bottom = np.hstack([np.zeros((r, n)), self.Aw])
        return _frozen(np.vstack([top, bottom]))

    @cached_property
    def C_aug(self) -> np.ndarray:
        """𝒞 = [C, 0] of (4)."""
        return _frozen(np.hstack([self.C, np.zeros((self.p, self.r))]))

    @cached_property
    def B_aug(self) -> np.ndarray:
        """ℬ = [B; 0] of (21)."""
        return _frozen(np.vstack([self.B, np.zeros((self.r, self.m))]))


@dataclass(frozen=True, eq=False)
class Gains:
    """Controller and observer gains of (10), (14).

    Parameters
    ----------
    K : array_like
        State-feedback gain, m x n; A + B K must be Schur (Assumption 5).
    L : array_like
        ESO gain ℒ, (n + r) x p; 𝒜 − ℒ𝒞 must be Schur (Assumption 5).
    Kw : array_like, optional
        Disturbance feed-forward gain on ω̂ = C_w χ̂, m x q. ``None`` means "compute it from the
        steady-state condition" (:func:`etpc.steady_state.k_w_steady_state`).

    Examples
    --------
    >>> p = Plant(A=[[1, 0.01], [0, 1]], B=[0, 0.001], F=[0, 0.001], C=[[1, 0]],
    ...           Cs=[[1, 0]], Ts=0.01)
    >>> g = Gains([[-50, -45]], [0.57, 3.62, 60]).checked(p)
    >>> g.K.shape, g.L.shape
    ((1, 2), (3, 1))
    """

    K: ArrayLike
    L: ArrayLike
    Kw: ArrayLike | None = None

    def checked(self, plant: Plant) -> Gains:
        """Validate the gains against ``plant`` (shapes and Assumption 5) and return them as arrays.

        Raises
        ------
        ModelError
            Naming the matrix (A + BK or 𝒜 − ℒ𝒞) that is not Schur, with its spectral radius.
        """
        K = as_matrix(self.K, "K", rows=plant.m, cols=plant.n)
        L = as_matrix(self.L, "L", rows=plant.n + plant.r, cols=plant.p)
        Kw = None if self.Kw is None else as_matrix(self.Kw, "k_w", rows=plant.m, cols=plant.q)
        rho_k = spectral_radius(plant.A + plant.B @ K)
        if rho_k >= 1:
            raise ModelError(f"K: A + BK is not Schur (spectral radius {rho_k:.6g}); Assumption 5")
        rho_l = spectral_radius(plant.A_aug - L @ plant.C_aug)
        if rho_l >= 1:
            raise ModelError(
                f"L: 𝒜 − ℒ𝒞 is not Schur (spectral radius {rho_l:.6g}); Assumption 5"
            )
        return Gains(K, L, Kw)
