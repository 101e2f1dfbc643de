"""Plant, exosystem and controller gains of the networked control system.

This module holds the objects every other part of the toolkit is built on:

* :class:`Plant` -- the discrete LTI plant (1) ``x+ = A x + B u + F w``, ``y = C x``,
  ``y_s = C_s x`` sampled at ``Ts``, with the exosystem (3) ``chi+ = A_w chi``,
  ``omega = C_w chi`` of Assumption 4, and the augmented pair (4) ``(𝒜, 𝒞)`` used by the ESO.
* :class:`Gains` -- the gains ``K`` (state feedback), ``L`` (ESO gain ℒ) and ``K_w``
  (disturbance feed-forward) of (10), (14), with the check of Assumption 5.

Matrices are accepted as nested lists, numpy arrays or, for SISO plants, scalars.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["Plant", "Gains", "as_matrix", "spectral_radius", "ModelError"]


class ModelError(ValueError):
    """A plant or gain that cannot be used, with the name of the offending field."""


def as_matrix(value, name, rows=None, cols=None):
    """Return ``value`` as a finite 2-D float array, checking its shape.

    Parameters
    ----------
    value : scalar, sequence or array_like
        A scalar becomes a 1x1 matrix; a flat sequence becomes a column when ``cols == 1``
        or ``rows`` is not 1, and a row when ``rows == 1``.
    name : str
        Name used in error messages.
    rows, cols : int, optional
        Required shape; ``None`` accepts any.

    Returns
    -------
    numpy.ndarray
        Two-dimensional float array.

    Examples
    --------
    >>> as_matrix(2.0, "A").shape
    (1, 1)
    >>> as_matrix([1, 2], "K", rows=1).shape
    (1, 2)
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{name}: expected a number or a matrix of numbers ({exc})") from None
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        arr = arr.reshape(1, -1) if rows == 1 else arr.reshape(-1, 1)
    elif arr.ndim != 2:
        raise ModelError(f"{name}: expected a matrix, got an array with {arr.ndim} dimensions")
    if rows is not None and arr.shape[0] != rows or cols is not None and arr.shape[1] != cols:
        want = f"{rows if rows is not None else '*'}x{cols if cols is not None else '*'}"
        raise ModelError(f"{name}: expected shape {want}, got {arr.shape[0]}x{arr.shape[1]}")
    if not np.all(np.isfinite(arr)):
        raise ModelError(f"{name}: entries must be finite")
    return arr


def _frozen(arr):
    arr.setflags(write=False)
    return arr


def spectral_radius(M):
    """Largest eigenvalue modulus of the square matrix ``M``."""
    return float(np.max(np.abs(np.linalg.eigvals(M)))) if M.size else 0.0


@dataclass(frozen=True, eq=False)
class Plant:
    """Discrete LTI plant (1) with the exosystem (3) of Assumption 4.

    Parameters
    ----------
    A, B, F, C, Cs : array_like
        System matrices of (1): ``A`` n x n, ``B`` n x m, ``F`` n x q, ``C`` p x n, ``Cs`` p_s x n.
    Ts : float
        Sampling period in seconds (Assumption 1).
    Aw, Cw : array_like, optional
        Exosystem (3): ``Aw`` r x r with spectral radius <= 1, ``Cw`` q x r. Default: a
        step-type disturbance, ``Aw = I_q``, ``Cw = I_q``.

    Raises
    ------
    ModelError
        On a shape mismatch, a non-finite entry, a singular ``A`` (the predictor (11)-(17)
        needs A^-1), a singular ``Aw`` (the ESO needs 𝒜^-d) or ``rho(Aw) > 1``.

    Examples
    --------
    >>> p = Plant(A=[[1, 0.01], [0, 1]], B=[0, 0.001], F=[0, 0.001], C=[[1, 0]],
    ...           Cs=[[1, 0]], Ts=0.01)
    >>> p.n, p.m, p.q, p.p, p.r
    (2, 1, 1, 1, 1)
    """

    A: np.ndarray
    B: np.ndarray
    F: np.ndarray
    C: np.ndarray
    Cs: np.ndarray
    Ts: float
    Aw: np.ndarray = None
    Cw: np.ndarray = None

    def __post_init__(self):
        A = as_matrix(self.A, "A")
        n = A.shape[0]
        if A.shape[1] != n:
            raise ModelError(f"A: expected a square matrix, got {A.shape[0]}x{A.shape[1]}")
        B = as_matrix(self.B, "B", rows=n)
        F = as_matrix(self.F, "F", rows=n)
        C = as_matrix(self.C, "C", cols=n)
        Cs = as_matrix(self.Cs, "Cs", cols=n)
        q = F.shape[1]
        Aw = np.eye(q) if self.Aw is None else as_matrix(self.Aw, "Aw")
        r = Aw.shape[0]
        if Aw.shape[1] != r:
            raise ModelError(f"Aw: expected a square matrix, got {Aw.shape[0]}x{Aw.shape[1]}")
        Cw = np.eye(q) if self.Cw is None else as_matrix(self.Cw, "Cw", rows=q, cols=r)
        try:
            Ts = float(self.Ts)
        except (TypeError, ValueError):
            raise ModelError(f"Ts: expected a positive number of seconds, got {self.Ts!r}") \
                from None
        if not np.isfinite(Ts) or Ts <= 0:
            raise ModelError(f"Ts: expected a positive number of seconds, got {self.Ts!r}")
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
        for key, val in dict(A=A, B=B, F=F, C=C, Cs=Cs, Ts=Ts, Aw=Aw, Cw=Cw).items():
            object.__setattr__(self, key, val)
        for arr in (A, B, F, C, Cs, Aw, Cw):
            _frozen(arr)

    @property
    def n(self):
        """State dimension."""
        return self.A.shape[0]

    @property
    def m(self):
        """Input dimension."""
        return self.B.shape[1]

    @property
    def q(self):
        """Disturbance dimension."""
        return self.F.shape[1]

    @property
    def p(self):
        """Measured-output dimension."""
        return self.C.shape[0]

    @property
    def ps(self):
        """Controlled-output dimension."""
        return self.Cs.shape[0]

    @property
    def r(self):
        """Exosystem dimension."""
        return self.Aw.shape[0]

    @cached_property
    def A_aug(self):
        """𝒜 = [[A, F C_w], [0, A_w]] of (4), size n + r."""
        n, r = self.n, self.r
        top = np.hstack([self.A, self.F @ self.Cw])
        bottom = np.hstack([np.zeros((r, n)), self.Aw])
        return _frozen(np.vstack([top, bottom]))

    @cached_property
    def C_aug(self):
        """𝒞 = [C, 0] of (4)."""
        return _frozen(np.hstack([self.C, np.zeros((self.p, self.r))]))

    @cached_property
    def B_aug(self):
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

    K: np.ndarray
    L: np.ndarray
    Kw: np.ndarray = None

    def checked(self, plant):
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
