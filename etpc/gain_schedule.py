"""The delay-scheduled ESO matrices of (14), (16), (17), precomputed for every SC delay d.

The gain-scheduled predictor ESO is

    ẑ_{k+1} = 𝒜 ẑ_k + ℬ̃ u_k + 𝒜^d ℒ e_k                                             (14)
    e_k = ỹ_{k-d} − 𝒞𝒜^{-d} ẑ_k + C A^{-d} (Φ_k(h_1) + Φ_k(h_2) + Ω_k(d))             (16)
    Ω_k(d) = Σ_{j=1}^{d} A^{j-1} B ū_{k-j}                                             (17)

with ū_j the input the actuator applied at j. Substituting (16) into (14) gives, for each d,

    ẑ_{k+1} = Z_d ẑ_k + 𝒜^d ℒ ỹ_{k-d} + U_d û + V_d ū̂ + ℬ̃ u_k

where û and ū̂ are windows of past controller outputs and applied inputs, oldest first. This
module builds Z_d, 𝒜^d ℒ, U_d, V_d once, for 0 <= d <= h_2^SC, so a controller step does a table
look-up and a few products: no matrix power inside a step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .artstein import inverse_powers, omega_coefficients

__all__ = ["GainSchedule", "gain_schedule"]


@dataclass(frozen=True, eq=False)
class GainSchedule:
    """Per-delay ESO matrices; index ``d`` runs over 0..h_2^SC.

    Attributes
    ----------
    window : int
        Length W of the input windows (oldest first: lags W, W-1, ..., 1).
    Z : ndarray (h2+1, n+r, n+r)
        𝒜 − 𝒜^d ℒ 𝒞 𝒜^{-d}.
    AdL : ndarray (h2+1, n+r, p)
        𝒜^d ℒ, the gain on ỹ_{k-d}.
    U : ndarray (h2+1, n+r, W*m)
        𝒜^d ℒ C A^{-d} times the Φ coefficients (13), on the controller-output window.
    V : ndarray (h2+1, n+r, W*m)
        𝒜^d ℒ C A^{-d} times the Ω coefficients (17), on the applied-input window.
    CAd : ndarray (h2+1, p, n+r)
        𝒞𝒜^{-d}, for analysis.
    """

    window: int
    Z: np.ndarray
    AdL: np.ndarray
    U: np.ndarray
    V: np.ndarray
    CAd: np.ndarray


def _on_window(coeffs, window, m):
    """Place lag-indexed blocks ``coeffs[l-1]`` (rows x m) on an oldest-first window of length W."""
    out = np.zeros((coeffs.shape[1], window * m))
    for lag in range(1, min(len(coeffs), window) + 1):
        col = (window - lag) * m
        out[:, col:col + m] = coeffs[lag - 1]
    return out


def gain_schedule(plant, L, h2_sc, art, window):
    """Precompute :class:`GainSchedule` for SC delays 0..h2_sc.

    Parameters
    ----------
    plant : Plant
    L : ndarray, (n+r) x p
        ESO gain ℒ.
    h2_sc : int
        Upper SC delay bound; the schedule covers 0 <= d <= h2_sc (docs/theory.md, section 6).
    art : Artstein
        Artstein matrices for the CA bounds (gives the Φ coefficients).
    window : int
        Window length W >= max(h2_sc, art.h2).
    """
    if window < max(h2_sc, art.h2):
        raise ValueError(f"window {window} shorter than the delays it must cover")
    A, B, C = plant.A, plant.B, plant.C
    Aa, Ca = plant.A_aug, plant.C_aug
    Aa_inv = inverse_powers(Aa, h2_sc + 1)
    A_inv = inverse_powers(A, h2_sc + 1)
    phi_w = _on_window(art.phi, window, plant.m)
    omega_c = omega_coefficients(A, B, h2_sc)
    nz, p = Aa.shape[0], plant.p
    Z = np.empty((h2_sc + 1, nz, nz))
    U = np.empty((h2_sc + 1, nz, window * plant.m))
    V = np.empty_like(U)
    CAd = np.empty((h2_sc + 1, p, nz))
    AdL = np.empty((h2_sc + 1, nz, p))
    Ad = np.eye(nz)
    for d in range(h2_sc + 1):
        AdL[d] = Ad @ L
        CAd[d] = Ca @ Aa_inv[d]
        gain = AdL[d] @ C @ A_inv[d]
        Z[d] = Aa - AdL[d] @ CAd[d]
        U[d] = gain @ phi_w
        V[d] = gain @ _on_window(omega_c[:d], window, plant.m)
        Ad = Aa @ Ad
    return GainSchedule(window, Z, AdL, U, V, CAd)
