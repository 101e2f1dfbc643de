"""The event-triggered predictor-based controller with gain-scheduled ESO, (8)-(17).

One class, :class:`ETPController`, implements all three kinds the paper compares:

* ``proposed`` -- Artstein reduction (11)-(13), (15) over the CA bounds, the gain-scheduled
  predictor ESO (14), (16), (17) over the SC bounds, the law (10) and the trigger (8)-(9);
* ``nocomp`` -- Remark 2's ESO (20)-(21): the same equations with h_1 = h_2 = 0 on both links,
  which is exactly how the paper obtains (20)-(21) from (10), (14);
* ``delayfree`` -- the proposed scheme on a network without delays (the simulator removes the
  delays; the controller is the proposed one with bounds 0).

Which inputs the actuator applied (Ω_k, (17)) is taken from the simulator (``oracle``, as the
paper assumes) or rebuilt from acknowledgements carried by sensor packets (``acknowledged``,
docs/theory.md, section 7): a sensor packet measured at s carries the timestamp of the control
packet the actuator applied over [s−1, s); the controller assumes that CA delay persists after
s − 1.
"""

from __future__ import annotations

import numpy as np

from . import kernel_state as ks
from ._jit import kernel as kn
from .artstein import artstein
from .event_trigger import EventTrigger
from .gain_schedule import gain_schedule
from .model import Gains
from .steady_state import checked_k_w, setpoint_feedforward

__all__ = ["ETPController", "KINDS", "APPLIED_INPUTS", "make_controller"]

KINDS = ("proposed", "nocomp", "delayfree")
APPLIED_INPUTS = ("oracle", "acknowledged")


class ETPController:
    """Controller of (8)-(17) for one plant, gain set, delay bounds and trigger.

    Parameters
    ----------
    plant : Plant
    gains : Gains
        ``K``, ``L`` and optionally ``Kw`` (``None``: from the steady-state condition).
    sc_bounds, ca_bounds : (int, int)
        Declared (h_1, h_2) on each link, Assumption 3.
    sigma_u : float
        Trigger threshold σ_u of (9); 0 is time-triggered.
    omega_u : array_like
        Trigger weight Ω_u of (9).
    applied_inputs : {"oracle", "acknowledged"}
        Where Ω_k's applied inputs come from (module docstring).
    kind : {"proposed", "nocomp", "delayfree"}
        ``nocomp`` ignores the bounds given and uses 0 (Remark 2).

    Examples
    --------
    >>> from etpc.model import Plant, Gains
    >>> p = Plant(A=[[1, 0.01], [0, 1]], B=[0, 0.001], F=[0, 0.001], C=[[1, 0]],
    ...           Cs=[[1, 0]], Ts=0.01)
    >>> c = ETPController(p, Gains([[-50, -45]], [0.57, 3.62, 60]), (1, 17), (1, 17),
    ...                   sigma_u=0.01, omega_u=1)
    >>> round(float(c.k_w[0, 0]), 3)
    -1.407
    >>> u_tilde, u, sent = c.step(0, 0, np.array([0.0]), np.array([0.1]))
    >>> sent
    True
    """

    def __init__(self, plant, gains, sc_bounds, ca_bounds, sigma_u, omega_u,
                 applied_inputs="oracle", kind="proposed"):
        if kind not in KINDS:
            raise ValueError(f"controller.kind: expected one of {', '.join(KINDS)}, got {kind!r}")
        if applied_inputs not in APPLIED_INPUTS:
            raise ValueError(f"controller.applied_inputs: expected one of "
                             f"{', '.join(APPLIED_INPUTS)}, got {applied_inputs!r}")
        gains = gains.checked(plant)
        if kind == "nocomp":
            sc_bounds = ca_bounds = (0, 0)
        self.kind = kind
        self.plant = plant
        self.applied_inputs = applied_inputs
        self.sc_bounds = tuple(int(h) for h in sc_bounds)
        self.ca_bounds = tuple(int(h) for h in ca_bounds)
        self.art = artstein(plant.A, plant.B, *self.ca_bounds)
        self.K = gains.K
        self.L = gains.L
        self.K_z = self.art.k_z(gains.K)
        self.k_w_auto = gains.Kw is None
        sol = checked_k_w(plant, self.K_z, self.art) if gains.Kw is None else None
        self.k_w = gains.Kw if sol is None else sol.k_w
        # how far the auto K_w can be trusted (None: given by the user)
        self.k_w_condition = None if sol is None else float(sol.condition)
        self.N_r = setpoint_feedforward(plant, self.K_z, self.art)
        # 𝒦 = [K_z, K_w C_w] acts on ẑ̄ = [ẑ; χ̂] (docs/theory.md, section 1).
        self.K_aug = np.hstack([self.K_z, self.k_w @ plant.Cw])
        self.B_tilde_aug = np.vstack([self.art.B_tilde, np.zeros((plant.r, plant.m))])
        h2_sc, h2_ca = self.sc_bounds[1], self.ca_bounds[1]
        self.window = max(h2_sc, h2_ca)
        self.schedule = gain_schedule(plant, gains.L, h2_sc, self.art, self.window)
        # One product on the interleaved [u_j, ū_j] rows of instants k−W..k.
        self._M = np.stack([_interleave(a, b, plant.m) for a, b in
                            zip(*_window_matrices(self.schedule, self.B_tilde_aug, plant.m))])
        self.trigger = EventTrigger(plant.m, sigma_u, omega_u, "u")
        # The ring of [u_j, ū_j] rows (etpc.kernel): W + 1 instants, and h_2^CA more when ū is
        # rebuilt from acknowledgements, each row stored twice so any window is contiguous.
        extra = h2_ca if applied_inputs == "acknowledged" else 0
        self._hist_len = self.window + 1 + extra
        self.consts = ks.ctrl_consts(self)
        self.reset()

    def reset(self):
        """Forget every estimate, input and acknowledgement."""
        self.state = ks.ctrl_state(self, 1)

    @property
    def z_hat(self):
        """The ESO estimate ẑ̄_k = [ẑ_k; χ̂_k] (a copy)."""
        return self.state.z[0].copy()

    def step(self, k, timestamp, y_tilde, r, ack=None):
        """One sample: law (10), trigger (8)-(9), ESO update (14).

        Parameters
        ----------
        k : int
            Current sample.
        timestamp : int or None
            Timestamp T <= k of the newest sensor packet in the controller's buffer (None:
            none yet).
        y_tilde : array_like (p,), or a number when p = 1
            Its payload ỹ_T (ignored when ``timestamp`` is None).
        r : array_like (p_s,), or a number when p_s = 1
            Set-point for y_s.
        ack : int or None
            For ``acknowledged``: the timestamp of the control packet applied over [T−1, T).

        Returns
        -------
        u_tilde, u : ndarray (m,)
            Candidate ũ_k (10) and the value u_k kept by (8).
        sent : bool
            Whether (9) fired (a CA packet must be sent).

        Raises
        ------
        ValueError
            A timestamp later than k, or an argument of the wrong shape (the message names it).
        """
        p = self.plant
        k = _whole(k, "k")
        if timestamp is None:
            T, y = -1, np.zeros(p.p)
        else:
            T = _whole(timestamp, "timestamp")
            if T > k:
                raise ValueError(f"timestamp: {T} is later than k = {k} (a delay d = k − T "
                                 "must be >= 0)")
            y = _vector(y_tilde, p.p, "y_tilde")
        r = _vector(r, p.ps, "r")
        ack = -1 if ack is None else _whole(ack, "ack")
        st = self.state
        sent = kn.controller_sample(self.consts, st, 0, k, T, y, ack, r)
        return st.u_tilde[0].copy(), st.u_held[0].copy(), bool(sent)

    def record_applied(self, k, u_applied):
        """``oracle`` only: the input the actuator applied at k (handed over by the simulator)."""
        kn.record_applied(self.consts, self.state, 0, _whole(k, "k"),
                          _vector(u_applied, self.plant.m, "u_applied"))

    @property
    def needs_applied(self):
        return self.applied_inputs == "oracle"


def _whole(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name}: expected a whole number, got {value!r}")
    return int(value)


def _vector(value, size, name):
    """``value`` as a float vector of ``size`` entries (a number when size is 1)."""
    try:
        v = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected {size} numbers, got {value!r}") from None
    if v.ndim == 0 and size == 1:
        v = v.reshape(1)
    if v.shape != (size,):
        raise ValueError(f"{name}: expected shape ({size},), got shape {v.shape}")
    return v


def _window_matrices(schedule, B_tilde_aug, m):
    """Per-d matrices on the input windows of instants k−W..k (oldest first, lag 0 last).

    The u-window carries the Φ terms of (16) plus ℬ̃ u_k of (14) at lag 0; the applied-input
    window carries Ω_k(d) of (17), which has no lag-0 term.
    """
    count, nz, _ = schedule.U.shape
    lag0 = np.broadcast_to(B_tilde_aug, (count, nz, m))
    on_u = np.concatenate([schedule.U, lag0], axis=2)
    on_applied = np.concatenate([schedule.V, np.zeros((count, nz, m))], axis=2)
    return on_u, on_applied


def _interleave(on_u, on_applied, m):
    """Columns ordered like the kernel's input ring: [u_j, ū_j] for each instant j."""
    nz = on_u.shape[0]
    return np.concatenate([on_u.reshape(nz, -1, m), on_applied.reshape(nz, -1, m)],
                          axis=2).reshape(nz, -1)


def make_controller(kind, plant, gains, sc_bounds, ca_bounds, sigma_u, omega_u,
                    applied_inputs="oracle"):
    """Build the controller of ``kind``; ``delayfree`` gets zero bounds (its network has none)."""
    if kind == "delayfree":
        sc_bounds = ca_bounds = (0, 0)
    return ETPController(plant, Gains(gains.K, gains.L, gains.Kw), sc_bounds, ca_bounds,
                         sigma_u, omega_u, applied_inputs, kind)
