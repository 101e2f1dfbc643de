"""The named tuples the compiled loop (:mod:`etpc.kernel`) works on, importable without numba.

Their fields are documented in :mod:`etpc.kernel`; :mod:`etpc.kernel_state` builds them. They
live apart from the compiled rules so that a run served by the ahead-of-time compiled loop
(:mod:`etpc._aot`) never imports numba.
"""

from __future__ import annotations

from collections import namedtuple

__all__ = ["Ctrl", "CtrlState", "Sensor", "SensorState", "LinkState", "Log", "Acc",
           "SENT", "LOST", "DISORDER", "VIOLATIONS"]

Ctrl = namedtuple("Ctrl", "K_aug N_r A_aug B_tilde_aug Z AdL M window hist_len h2_sc h2_ca "
                          "acknowledged sigma_u omega_u")
CtrlState = namedtuple("CtrlState", "z u_held first hist ack_delay ack_from u_tilde z_next")
Sensor = namedtuple("Sensor", "sigma_y omega_y")
SensorState = namedtuple("SensorState", "y_held first packet")
LinkState = namedtuple("LinkState", "delays loss cap h1 h2 run_losses stamp arrival due payload "
                                    "T held latest_send last_send counts sent lost discarded "
                                    "dar")
Log = namedtuple("Log", "x y y_s u_tilde u u_applied z_hat d_sc d_ca sc_sent ca_sent "
                        "violation_sc violation_ca")
Acc = namedtuple("Acc", "err_sum tail max_err finite k_done stop")

#: Columns of ``LinkState.counts``.
SENT, LOST, DISORDER, VIOLATIONS = 0, 1, 2, 3
