"""Artstein's reduction with two delays, (11)-(13) and (15), and the sums the ESO needs, (17).

Artstein's transformation averaged over the two CA delay bounds h_1, h_2 is

    z_k = x_k + Φ_k(h_1) + Φ_k(h_2),   Φ_k(h) = ½ Σ_{i=0}^{h-1} A^{-i-1} B u_{k-h+i}     (12)-(13)

which turns the delayed plant into z_{k+1} = A z_k + B̃ u_k + G w_{d,k} + F w_k with
B̃ = ½(A^{-h_1} + A^{-h_2}) B (15) and G = (τ_CA / 2) B (docs/theory.md, section 3). Every
quantity here is a pure function of (A, B, h_1, h_2) and is computed once, when a controller is
built.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Artstein", "artstein", "omega_coefficients", "inverse_powers"]


def inverse_powers(A, count):
    """Return ``[A^0, A^-1, ..., A^-(count-1)]`` as an array of shape (count, n, n)."""
    n = A.shape[0]
    Ainv = np.linalg.inv(A)
    out = np.empty((max(count, 1), n, n))
    out[0] = np.eye(n)
    for i in range(1, count):
        out[i] = out[i - 1] @ Ainv
    return out[:count]


@dataclass(frozen=True, eq=False)
class Artstein:
    """Precomputed matrices of Artstein's reduction for CA delay bounds (h_1, h_2).

    Attributes
    ----------
    h1, h2 : int
        CA delay bounds of (2).
    Xi : ndarray, n x n
        Ξ₂ = ½(A^{-h_1} + A^{-h_2}) (proof of Corollary 1); B̃ = Ξ₂ B and K_z = K Ξ₂^{-1}.
    B_tilde : ndarray, n x m
        B̃ of (15).
    Gamma1 : ndarray, n x m
        Γ₁ = ½ Σ_{i=1,2} Σ_{j=0}^{h_i-1} A^{-j-1} B (docs/theory.md, section 4).
    phi : ndarray, h2 x n x m
        ``phi[l-1]`` multiplies u_{k-l} in Φ_k(h_1) + Φ_k(h_2), l = 1..h_2.
    G : ndarray, n x m
        (τ_CA / 2) B, the gain of w_d in the z dynamics (docs/theory.md, section 3).
    """

    h1: int
    h2: int
    Xi: np.ndarray
    B_tilde: np.ndarray
    Gamma1: np.ndarray
    phi: np.ndarray
    G: np.ndarray

    def k_z(self, K):
        """K_z = 2 K (A^{-h_1} + A^{-h_2})^{-1} of (11)."""
        return np.linalg.solve(self.Xi.T, np.asarray(K, dtype=float).T).T

    def phi_sum(self, u_past):
        """Φ_k(h_1) + Φ_k(h_2) for ``u_past[l-1] = u_{k-l}``, l = 1..h_2 (reference form)."""
        return np.einsum("lnm,lm->n", self.phi, np.asarray(u_past, dtype=float)[: self.h2])


def artstein(A, B, h1, h2):
    """Build :class:`Artstein` for the plant pair (A, B) and CA delay bounds h1 <= h2.

    Parameters
    ----------
    A : ndarray, n x n
        Invertible state matrix.
    B : ndarray, n x m
        Input matrix.
    h1, h2 : int
        CA delay bounds, 0 <= h1 <= h2.

    Returns
    -------
    Artstein

    Examples
    --------
    >>> import numpy as np
    >>> a = artstein(np.array([[1.0, 0.01], [0, 1]]), np.array([[0], [0.001]]), 0, 0)
    >>> bool(np.allclose(a.B_tilde, [[0], [0.001]])), a.phi.shape
    (True, (0, 2, 1))
    """
    h1, h2 = int(h1), int(h2)
    if not 0 <= h1 <= h2:
        raise ValueError(f"CA delay bounds: need 0 <= h1 <= h2, got h1={h1}, h2={h2}")
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    Ainv = inverse_powers(A, h2 + 2)
    Xi = 0.5 * (Ainv[h1] + Ainv[h2])
    phi = np.zeros((h2, A.shape[0], B.shape[1]))
    for h in (h1, h2):
        for lag in range(1, h + 1):
            phi[lag - 1] += 0.5 * Ainv[h - lag + 1] @ B
    return Artstein(
        h1=h1,
        h2=h2,
        Xi=Xi,
        B_tilde=Xi @ B,
        Gamma1=phi.sum(axis=0) if h2 else np.zeros_like(B),
        phi=phi,
        G=0.5 * (h2 - h1) * B,
    )


def omega_coefficients(A, B, d_max):
    """Coefficients of Ω_k(d) in (17): Ω_k(d) = Σ_{j=1}^{d} A^{j-1} B ū_{k-j}.

    Returns an array of shape (d_max, n, m) whose entry ``j-1`` is A^{j-1} B; Ω_k(d) uses the
    first d of them, applied to the inputs ū the actuator applied at k-1, ..., k-d.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    out = np.empty((d_max, A.shape[0], B.shape[1]))
    M = B.copy()
    for j in range(d_max):
        out[j] = M
        M = A @ M
    return out
