"""A literal transcription of (9)-(17), forming every matrix power at every sample: the oracle.

:class:`ReferenceController` is the straightforward implementation the toolkit is checked
against: it is slow on purpose (matrix powers and the sums (13), (17) evaluated term by term
inside each step) and imports nothing from the code it checks -- Artstein's B̃ (15) and Γ₁, the
steady-state K_w and the set-point feed-forward N_r (docs/theory.md, sections 4, 5 and 8) and
the trigger (9) are written out again here, from the equations. Only the ``oracle``
applied-input mode is transcribed.
"""

from __future__ import annotations

import numpy as np
from numpy.linalg import inv, matrix_power

__all__ = ["ReferenceController"]


def _inv_pow(A, i):
    return matrix_power(inv(A), i)


class ReferenceController:
    """Same ``step``/``record_applied`` interface as :class:`~etpc.controller.ETPController`
    (``oracle`` mode only), from the plant matrices and gains alone.

    Parameters
    ----------
    plant : Plant
    gains : Gains
    sc_bounds, ca_bounds : (int, int)
    sigma_u, omega_u : float, array_like
        Trigger (9).
    kind : {"proposed", "nocomp", "delayfree"}
        ``nocomp`` uses h_1 = h_2 = 0 on both links (Remark 2).
    """

    needs_applied = True

    def __init__(self, plant, gains, sc_bounds, ca_bounds, sigma_u, omega_u, kind="proposed"):
        if kind == "nocomp":
            sc_bounds = ca_bounds = (0, 0)
        self.plant, self.kind = plant, kind
        self.h1s, self.h2s = sc_bounds
        self.h1c, self.h2c = ca_bounds
        A, B = plant.A, plant.B
        h1, h2 = self.h1c, self.h2c
        self.B_tilde = 0.5 * (_inv_pow(A, h1) + _inv_pow(A, h2)) @ B                    # (15)
        self.K_z = 2 * np.asarray(gains.K) @ inv(_inv_pow(A, h1) + _inv_pow(A, h2))    # (11)
        # Γ₁ = ½ Σ_{h ∈ {h1, h2}} Σ_{i=0}^{h−1} A^{−i−1} B: Φ_k(h_1) + Φ_k(h_2) for constant u.
        self.Gamma1 = 0.5 * sum((_inv_pow(A, i + 1) @ B for h in (h1, h2) for i in range(h)),
                                np.zeros_like(B))
        self.k_w_auto = gains.Kw is None
        self.k_w = self._k_w() if gains.Kw is None else np.asarray(gains.Kw, dtype=float)
        self.N_r = self._n_r()
        self.L = np.asarray(gains.L, dtype=float)
        self.sigma_u = float(sigma_u)
        self.omega_u = np.atleast_2d(np.asarray(omega_u, dtype=float))
        self.u_sent = None
        self.z_hat = np.zeros(plant.n + plant.r)
        self.u = {}
        self.u_bar = {}

    def _k_w(self):
        """Steady state z = A z + B̃ u + F ω, u = K_z z + K_w ω, x = z − Γ₁ u, C_s x = 0."""
        p = self.plant
        M = inv(np.eye(p.n) - p.A - self.B_tilde @ self.K_z)
        left = np.eye(p.n) - self.Gamma1 @ self.K_z
        T = p.Cs @ (left @ M @ self.B_tilde - self.Gamma1)
        return np.linalg.lstsq(T, -p.Cs @ left @ M @ p.F, rcond=None)[0]

    def _n_r(self):
        """[A − I, B; C_s, 0][x_r; u_r] = [0; r]; N_r = U_r − K_z (X_r + Γ₁ U_r)."""
        p = self.plant
        M = np.block([[p.A - np.eye(p.n), p.B], [p.Cs, np.zeros((p.ps, p.m))]])
        sol = np.linalg.lstsq(M, np.vstack([np.zeros((p.n, p.ps)), np.eye(p.ps)]),
                              rcond=None)[0]
        Xr, Ur = sol[:p.n], sol[p.n:]
        return Ur - self.K_z @ (Xr + self.Gamma1 @ Ur)

    def _u(self, j):
        return self.u.get(j, np.zeros(self.plant.m))

    def _phi(self, k, h):
        """Φ_k(h) of (13)."""
        A, B = self.plant.A, self.plant.B
        return 0.5 * sum((_inv_pow(A, i + 1) @ B @ self._u(k - h + i) for i in range(h)),
                         np.zeros(self.plant.n))

    def _omega(self, k, d):
        """Ω_k(d) of (17) with the applied inputs ū."""
        A, B = self.plant.A, self.plant.B
        return sum((matrix_power(A, d - i - 1) @ B @ self.u_bar.get(k - d + i, np.zeros(B.shape[1]))
                    for i in range(d)), np.zeros(self.plant.n))

    def _trigger(self, u_tilde):
        """(8)-(9): keep the last sent value unless the relative error exceeds σ_u."""
        if self.u_sent is not None and self.sigma_u > 0:
            e = u_tilde - self.u_sent
            if not e @ self.omega_u @ e > self.sigma_u * (u_tilde @ self.omega_u @ u_tilde):
                return self.u_sent, False
        self.u_sent = np.array(u_tilde)
        return self.u_sent, True

    def step(self, k, timestamp, y_tilde, r, ack=None):
        p = self.plant
        Aa, Ca = p.A_aug, p.C_aug
        B_tilde_aug = np.vstack([self.B_tilde, np.zeros((p.r, p.m))])
        z = self.z_hat
        u_tilde = self.K_z @ z[:p.n] + self.k_w @ p.Cw @ z[p.n:] + self.N_r @ r  # (10)
        u, sent = self._trigger(u_tilde)
        z_next = Aa @ z + B_tilde_aug @ u
        if timestamp is not None:
            d = min(k - timestamp, self.h2s)
            e = (y_tilde - Ca @ matrix_power(inv(Aa), d) @ z
                 + p.C @ matrix_power(inv(p.A), d)
                 @ (self._phi(k, self.h1c) + self._phi(k, self.h2c) + self._omega(k, d)))  # (16)
            z_next = z_next + matrix_power(Aa, d) @ self.L @ e  # (14)
        self.u[k] = u
        self.z_hat = z_next
        return u_tilde, u, sent

    def record_applied(self, k, u_applied):
        self.u_bar[k] = np.array(u_applied)
