"""The Hover's own rules in plain Python: its constants, its encoder, motors, mixer and set-points.

:mod:`testbed.loop` compiles these same functions for its sample loop; :mod:`testbed.plant`
calls them directly, so building a plant or running it ahead-of-time compiled
(:mod:`etpc._aot`) imports no numba. Both give the same numbers: the same IEEE operations.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

__all__ = ["Hover", "HoverState", "quantize", "motor", "mix", "setpoint_arrays", "setpoint"]

#: Constants of one Hover: the encoder, mixer and motor limits, the local loops, the model's
#: addresses of roll (``q_roll``, ``v_roll``) and of pitch/yaw (−1 when locked), and the
#: pitch/yaw set-points as step times (s) and values (rad), ``sp_*_t``/``sp_*_v``.
Hover = namedtuple("Hover", "counts scale bias dead_zone saturation Ts roll_range q_roll v_roll "
                            "q_pitch kp_pitch kd_pitch q_yaw kp_yaw kd_yaw nstep "
                            "sp_pitch_t sp_pitch_v sp_yaw_t sp_yaw_v")
#: Per instance: the last pitch/yaw encoder angles (the PD's difference), the voltages the
#: motors act on over the current sample, and the telemetry log (``motors`` (B, N, 4): the
#: voltages acted on over the sample before k; ``joints`` (B, N, 3): yaw, pitch, roll at k;
#: N = 0 keeps none).
HoverState = namedtuple("HoverState", "last_enc applied motors joints")


def quantize(angle, counts):
    """The angle an encoder with ``counts`` per revolution reports (nearest count), rad."""
    return np.floor(angle * counts / (2.0 * np.pi) + 0.5) * (2.0 * np.pi / counts)


def motor(v, dead_zone, saturation):
    """The voltage a motor acts on: 0 inside ±``dead_zone``, clipped to ±``saturation``."""
    if -dead_zone < v < dead_zone:
        return 0.0
    return saturation if v > saturation else (-saturation if v < -saturation else v)


def mix(scale, bias, u, pitch, yaw):
    """(front, back, left, right) voltages: V_r − V_l = scale·u, V_f − V_b = pitch,
    V_r + V_l − V_f − V_b = yaw, around ``bias``."""
    half_roll, half_pitch, quarter_yaw = 0.5 * scale * u, 0.5 * pitch, 0.25 * yaw
    return (bias + half_pitch - quarter_yaw, bias - half_pitch - quarter_yaw,
            bias - half_roll + quarter_yaw, bias + half_roll + quarter_yaw)


def setpoint_arrays(steps):
    """``testbed.pitch_steps``/``yaw_steps`` ([[t, deg], ...]) as the (times in s, values in
    rad) arrays :func:`setpoint` reads."""
    times = np.array([float(t) for t, _ in steps], dtype=float)
    return times, np.radians(np.array([float(deg) for _, deg in steps], dtype=float))


def setpoint(times, values, t):
    """A piecewise-constant set-point at time ``t``: the value of the last step started by
    then (0 before the first), rad."""
    value = 0.0
    for i in range(times.shape[0]):
        if t >= times[i] - 1e-12:
            value = values[i]
    return value
