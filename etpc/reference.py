"""A literal transcription of (10)-(17), forming every matrix power at every sample.

:class:`ReferenceController` is the straightforward implementation the issue compares against:
it is slow on purpose (matrix powers and the sums (13), (17) evaluated term by term inside each
step) and shares no precomputed matrix with :class:`etpc.controller.ETPController`. It serves as
the test oracle for the precomputed gain schedule and as the benchmark baseline.
Only the ``oracle`` applied-input mode is transcribed.
"""

from __future__ import annotations

import numpy as np
from numpy.linalg import inv, matrix_power

from .artstein import artstein
from .event_trigger import EventTrigger
from .steady_state import k_w_steady_state, setpoint_feedforward

__all__ = ["ReferenceController"]


class ReferenceController:
    """Same interface as :class:`~etpc.controller.ETPController` (``oracle`` mode only)."""

    needs_applied = True

    def __init__(self, plant, gains, sc_bounds, ca_bounds, sigma_u, omega_u, kind="proposed"):
        if kind == "nocomp":
            sc_bounds = ca_bounds = (0, 0)
        self.plant, self.kind = plant, kind
        self.h1s, self.h2s = sc_bounds
        self.h1c, self.h2c = ca_bounds
        A, B = plant.A, plant.B
        self.K_z = 2 * np.asarray(gains.K) @ inv(matrix_power(inv(A), self.h1c)
                                                 + matrix_power(inv(A), self.h2c))  # (11)
        art = artstein(A, B, self.h1c, self.h2c)
        self.k_w_auto = gains.Kw is None
        self.k_w = k_w_steady_state(plant, self.K_z, art) if gains.Kw is None else gains.Kw
        self.N_r = setpoint_feedforward(plant, self.K_z, art)
        self.L = np.asarray(gains.L, dtype=float)
        self.trigger = EventTrigger(plant.m, sigma_u, omega_u)
        self.z_hat = np.zeros(plant.n + plant.r)
        self.u = {}
        self.u_bar = {}

    def _u(self, j):
        return self.u.get(j, np.zeros(self.plant.m))

    def _phi(self, k, h):
        """Φ_k(h) of (13)."""
        A, B = self.plant.A, self.plant.B
        return 0.5 * sum((matrix_power(inv(A), i + 1) @ B @ self._u(k - h + i)
                          for i in range(h)), np.zeros(self.plant.n))

    def _omega(self, k, d):
        """Ω_k(d) of (17) with the applied inputs ū."""
        A, B = self.plant.A, self.plant.B
        return sum((matrix_power(A, d - i - 1) @ B @ self.u_bar.get(k - d + i, np.zeros(B.shape[1]))
                    for i in range(d)), np.zeros(self.plant.n))

    def step(self, k, timestamp, y_tilde, r, ack=None):
        p = self.plant
        Aa, Ca = p.A_aug, p.C_aug
        B_tilde = 0.5 * (matrix_power(inv(p.A), self.h1c) + matrix_power(inv(p.A), self.h2c)) @ p.B
        B_tilde_aug = np.vstack([B_tilde, np.zeros((p.r, p.m))])
        z = self.z_hat
        u_tilde = self.K_z @ z[:p.n] + self.k_w @ p.Cw @ z[p.n:] + self.N_r @ r  # (10)
        u, sent = self.trigger.update(u_tilde)  # (8)-(9)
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
