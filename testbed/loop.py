"""The test-bed sample, compiled: encoders, local loops, mixer, motor limits and MuJoCo steps.

:func:`run_hover` is the closed loop of :mod:`etpc.simulate` with the MuJoCo Hover as plant:
for each sample it reads the roll encoder (event 1), runs :func:`etpc.kernel.sample` (events
2-5), forms the voltages (:func:`hover_command`) and calls MuJoCo's ``mj_step`` through its C
address ``nstep`` times (event 6) -- no Python in between. :class:`~testbed.plant.HoverPlant`
uses the same :func:`hover_output` and :func:`hover_command` in its per-sample methods, so a
run is the same whichever way it is driven. This module never imports MuJoCo: it receives the
addresses of ``mj_step`` and of the ``mjModel``/``mjData`` as integers, and the ``mjData``'s
``qpos``, ``qvel``, ``ctrl`` as arrays (views of MuJoCo's memory).
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from etpc import kernel as kn
from etpc._jit import jit

from . import hover_rules as hr

__all__ = ["Hover", "HoverState", "quantize", "motor", "mix", "setpoint_arrays", "setpoint",
           "hover_output", "hover_record", "hover_command", "step_model", "run_hover"]

# The Hover's plain rules (testbed/hover_rules.py), compiled here for the sample loop.
Hover, HoverState, setpoint_arrays = hr.Hover, hr.HoverState, hr.setpoint_arrays
quantize = jit(hr.quantize)
motor = jit(hr.motor)
mix = jit(hr.mix)
setpoint = jit(hr.setpoint)


@intrinsic
def _mj_step(typingctx, fn, model, data):
    """Call ``void mj_step(const mjModel*, mjData*)`` at address ``fn``."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(64), ir.IntType(64)])
        builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [args[1], args[2]])
        return context.get_dummy_value()
    return sig, codegen


@jit
def hover_output(hp, qpos, y, y_s):
    """(y_k, y_s,k): the roll encoder's angle and the true roll."""
    roll = qpos[hp.q_roll]
    y[0] = quantize(roll, hp.counts)
    y_s[0] = roll


@jit
def hover_record(hp, hs, b, k, qpos):
    """Row k of instance b's telemetry (when kept): the voltages of the sample before k and
    the joint angles at k (0 for a locked joint)."""
    if k >= hs.motors.shape[1]:
        return
    for i in range(4):
        hs.motors[b, k, i] = hs.applied[b, i]
    hs.joints[b, k, 0] = qpos[hp.q_yaw] if hp.q_yaw >= 0 else 0.0
    hs.joints[b, k, 1] = qpos[hp.q_pitch] if hp.q_pitch >= 0 else 0.0
    hs.joints[b, k, 2] = qpos[hp.q_roll]


@jit
def hover_command(hp, hs, b, k, qpos, u, ctrl):
    """Voltages of roll command ``u`` (V) at sample k into ``ctrl``: pitch/yaw PD on their
    encoders towards their set-points, the mixer around the bias, each motor's dead zone and
    saturation (testbed/plant.py)."""
    pitch = 0.0
    yaw = 0.0
    t = k * hp.Ts
    if hp.q_pitch >= 0:
        angle = quantize(qpos[hp.q_pitch], hp.counts)
        target = setpoint(hp.sp_pitch_t, hp.sp_pitch_v, t)
        pitch = hp.kp_pitch * (target - angle) - hp.kd_pitch * (angle - hs.last_enc[b, 0]) / hp.Ts
        hs.last_enc[b, 0] = angle
    if hp.q_yaw >= 0:
        angle = quantize(qpos[hp.q_yaw], hp.counts)
        target = setpoint(hp.sp_yaw_t, hp.sp_yaw_v, t)
        yaw = hp.kp_yaw * (target - angle) - hp.kd_yaw * (angle - hs.last_enc[b, 1]) / hp.Ts
        hs.last_enc[b, 1] = angle
    volts = mix(hp.scale, hp.bias, u, pitch, yaw)
    for i in range(4):
        v = motor(volts[i], hp.dead_zone, hp.saturation)
        hs.applied[b, i] = v
        ctrl[i] = v


@jit
def _diverged(hp, qpos, qvel, bound):
    roll = qpos[hp.q_roll]
    rate = qvel[hp.v_roll]
    if not (np.isfinite(roll) and np.isfinite(rate)):
        return True
    return abs(roll) > hp.roll_range or max(abs(roll), abs(rate)) > bound


@jit
def step_model(model, free, stops, qpos):
    """The model to step from ``qpos``: ``free`` (the same model with constraints switched
    off) when every limited joint is at least its margin from both stops -- MuJoCo then
    makes no constraint row, so the step is the same number for number -- else ``model``.
    ``stops``: a row (qpos address, lower, upper, margin) per limited joint; the distances
    are MuJoCo's own (``mj_instantiateLimit``), and NaN picks ``model``."""
    for i in range(stops.shape[0]):
        q = qpos[int(stops[i, 0])]
        if not (q - stops[i, 1] >= stops[i, 3] and stops[i, 2] - q >= stops[i, 3]):
            return model
    return free


@numba.njit(cache=True, nogil=True, _nrt=False)
def run_hover(c, cs, sen, ss, sc, ca, lg, acc, hp, hs, b, step_fn, model, free, data, qpos,
              qvel, ctrl, stops, w, ref, bound, k0, k1, scratch):
    """Samples k0..k1−1 of instance b on its MuJoCo Hover; stops (``acc.stop[b] = 3``) when
    the physics is no longer finite or leaves the roll range or ``bound``. Each physics step
    takes the model of :func:`step_model`. Releases the GIL, so instances may run on several
    threads. ``scratch``: (2, 1) numbers of this member's."""
    y = scratch[0]
    y_s = scratch[1]
    for k in range(k0, k1):
        hover_output(hp, qpos, y, y_s)
        hover_record(hp, hs, b, k, qpos)
        if lg.x.shape[1]:
            lg.x[b, k, 0] = qpos[hp.q_roll]
            lg.x[b, k, 1] = qvel[hp.v_roll]
        kn.sample(c, cs, sen, ss, sc, ca, lg, b, k, y, ref[k])
        kn.accumulate(acc, lg, b, k, y_s, ref[k])
        hover_command(hp, hs, b, k, qpos, ca.held[b, 0] + w[b, k, 0], ctrl)
        for _ in range(hp.nstep):
            _mj_step(step_fn, step_model(model, free, stops, qpos), data)
        if _diverged(hp, qpos, qvel, bound):
            acc.stop[b] = 3
            return
