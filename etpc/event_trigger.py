"""Relative event triggers (9) at the controller and (19) at the sensor.

A value v is sent when (v − v_sent)ᵀ Ω (v − v_sent) > σ vᵀ Ω v, where v_sent is the last value
sent on that link (docs/theory.md, section 2 fixes the stray transposes). σ = 0 is time-triggered
(Remark 1): every sample is sent. The first sample is always sent so that the receiver's
buffer holds a real value from the start.
"""

from __future__ import annotations

import numpy as np

from . import checks
from ._jit import kernel as kn

__all__ = ["event_trigger", "EventTrigger"]


def event_trigger(value, last_sent, omega, sigma):
    """Condition (9)/(19): True when ``value`` must be transmitted.

    Examples
    --------
    >>> import numpy as np
    >>> event_trigger(np.array([1.0]), np.array([0.9]), np.eye(1), 0.001)
    True
    >>> event_trigger(np.array([1.0]), np.array([0.9999]), np.eye(1), 0.001)
    False
    """
    value, last_sent = np.asarray(value, dtype=float), np.asarray(last_sent, dtype=float)
    return bool(kn.fires(value, last_sent, np.asarray(omega, dtype=float), float(sigma), False))


class EventTrigger:
    """Stateful trigger: holds the last sent value and counts transmissions.

    Parameters
    ----------
    dim : int
        Dimension of the triggered signal.
    sigma : float
        Threshold σ >= 0.
    omega : array_like
        Weight Ω, symmetric positive definite, dim x dim (a scalar for dim = 1).
    signal : str
        "u" or "y": error messages name ``trigger.sigma_<signal>`` and ``trigger.omega_<signal>``.
    """

    def __init__(self, dim, sigma, omega, signal="u"):
        self.sigma = checks.sigma(sigma, f"trigger.sigma_{signal}")
        self.omega = checks.positive_definite(omega, f"trigger.omega_{signal}", dim)
        self.dim = dim
        self.reset()

    def reset(self):
        self.held = np.zeros(self.dim)
        self.count = 0
        self._first = True

    def update(self, value):
        """Return (held value, fired) after offering ``value`` at this sample."""
        value = np.asarray(value, dtype=float).reshape(self.dim)
        if kn.fires(value, self.held, self.omega, self.sigma, self._first):
            self._first = False
            # A copy: the held value travels in packets and must not change with the caller's.
            self.held = np.array(value, dtype=float)
            self.count += 1
            return self.held, True
        return self.held, False
