"""The 3-DOF Hover as the hardware presents it: four motor voltages in, encoder angles out.

:class:`HoverPlant` puts the MuJoCo model in the place of :class:`etpc.simulate.LinearPlant`
(``output()``, ``advance(u, w)``, ``state``, ``check(bound)``), so ``etpc``'s closed loop
drives it unchanged. One sample of length T_s:

1. ``output()`` reads the encoders (``encoders()``: three counts, ``encoder_counts`` per
   revolution): y = the roll count in rad; y_s = the true roll (the controlled output of (36));
2. ``advance(u, w)`` forms the roll command u + w (the load disturbance (40) enters in software
   at the input, F = B in (36)), runs the pitch/yaw local loops on their encoder readings,
   mixes the commands into four voltages around the bias, applies each motor's dead zone and
   saturation, and holds them for ``T_s / physics_timestep`` MuJoCo steps (ZOH, Assumption 1).

The narrow interface is the point: replacing this class by a driver with the same four methods
would run the same controller code on the real hardware.
"""

from __future__ import annotations

import contextlib
import copy
import ctypes
import functools
import glob
import math
import os
import threading
from typing import TYPE_CHECKING

import numpy as np

from etpc._aot import KERNEL_SOURCES, Entry

from . import hover_rules as hr
from .model import TestbedError, compile_model, steps_per_sample

if TYPE_CHECKING:
    import mujoco

#: :func:`testbed.loop.run_hover`, served ahead-of-time compiled (:mod:`etpc._aot`); the
#: compiled :mod:`testbed.loop` (and numba) is imported only for the JIT paths.
_RUN_HOVER = Entry("etpc.testbed.loop", "run_hover",
                   sources=(*KERNEL_SOURCES, "etpc.testbed.hover_rules"))

__all__ = ["motor_voltage", "encoder_count", "quantize", "Mixer", "axis_gains", "HoverPlant",
           "MOTORS", "JOINTS"]

MOTORS = ("front", "back", "left", "right")
JOINTS = ("yaw", "pitch", "roll")


def _loop():
    """The compiled sample (:mod:`testbed.loop`, which imports numba), on first need."""
    from . import loop
    return loop


def motor_voltage(v, dead_zone, saturation):
    """The voltage a motor acts on: 0 inside ±``dead_zone``, clipped to ±``saturation``.

    Parameters
    ----------
    v : float
        Commanded voltage, V.
    dead_zone, saturation : float
        Half-width of the dead zone and saturation level, V (paper, Section 7: 0.5 and 10).

    Returns
    -------
    float

    Examples
    --------
    >>> [motor_voltage(v, 0.5, 10.0) for v in (0.3, -12.0, 2.0)]
    [0.0, -10.0, 2.0]
    """
    return float(hr.motor(float(v), float(dead_zone), float(saturation)))


def encoder_count(angle, counts):
    """The count an encoder with ``counts`` per revolution reports for ``angle`` (nearest).

    Examples
    --------
    >>> encoder_count(0.001, 8192), encoder_count(-0.001, 8192)
    (1, -1)
    """
    return math.floor(angle * counts / (2.0 * math.pi) + 0.5)


def quantize(angle, counts):
    """An angle as the encoder reports it: :func:`encoder_count` back in rad.

    Examples
    --------
    >>> round(quantize(0.001, 8192), 6)
    0.000767
    """
    return float(hr.quantize(float(angle), float(counts)))


class Mixer:
    """Roll, pitch and yaw commands to the voltages of the front, back, left and right motors.

    ``V_r − V_l = scale·u``, ``V_f − V_b = pitch``, ``V_r + V_l − V_f − V_b = yaw``, all four
    around ``bias``: the differentials of the manual's linear model (models/README.md).

    Examples
    --------
    >>> Mixer(0.5, 2.0).voltages(2.0, 0.0, 0.0)
    (2.0, 2.0, 1.5, 2.5)
    """

    def __init__(self, scale, bias):
        self.scale = float(scale)
        self.bias = float(bias)

    def voltages(self, u, pitch, yaw):
        return hr.mix(self.scale, self.bias, float(u), float(pitch), float(yaw))


def axis_gains(model):
    """Angular acceleration per volt of each mixer differential at the level pose, rad/s²/V.

    Computed from the compiled model (actuator moments and mass matrix), not from the
    manual's numbers, so a changed MJCF keeps the mixer consistent.

    Returns
    -------
    dict
        ``{"roll": K_f l / J_r, "pitch": K_f l / J_p, "yaw": K_t / J_y}`` for the joints
        present (``K_f l / J_r`` ≈ 0.42 with the default model).
    """
    import mujoco
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    moments = np.zeros((model.nu, model.nv))
    for i in range(model.nu):
        data.act[:] = 0.0
        data.act[i] = 1.0
        mujoco.mj_fwdActuation(model, data)
        moments[i] = data.qfrc_actuator
    accel = np.linalg.solve(M, moments.T).T          # row i: qacc per volt on motor i
    front, back, left, right = (model.actuator(name).id for name in MOTORS)
    combos = {"roll": (accel[right] - accel[left]) / 2, "pitch": (accel[front] - accel[back]) / 2,
              "yaw": (accel[right] + accel[left] - accel[front] - accel[back]) / 4}
    out = {}
    for name, row in combos.items():
        jid = model.joint(name).id if _has_joint(model, name) else -1
        if jid >= 0:
            out[name] = float(row[model.jnt_dofadr[jid]])
    return out


def _has_joint(model, name):
    import mujoco
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) >= 0


class HoverPlant:
    """The MuJoCo Hover with the :class:`etpc.simulate.LinearPlant` interface.

    Parameters
    ----------
    tb : dict
        Validated ``[testbed]`` section of a scenario.
    Ts : float
        Sampling period, s (the physics timestep must divide it).
    x0 : array_like, optional
        Initial (roll, roll rate) in rad, rad/s; default level and at rest.
    model : mujoco.MjModel, optional
        The physics model, already compiled from ``tb`` (plants of one batch with the same
        ``[testbed]`` section share one; ``mj_step`` only reads it). Default:
        ``compile_model(tb, Ts, visual=False)``.

    Attributes
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
        The physics the loop steps: the model without what only drawing uses
        (:func:`testbed.model.compile_model`, ``visual=False``), with MuJoCo's auto-reset
        and sensor stage switched off (``data.sensordata`` is not kept; :meth:`encoders`
        reads the joints). To draw, use :attr:`scene_model` and :meth:`scene_data`.
    mixer : Mixer
    roll_gain : float
        K_f l / J_r of the model, rad/s² per volt of V_r − V_l.
    ks : float
        Roll acceleration per volt of command u (``mixer.scale · roll_gain``), the K_s of (39).
    hold_gains : dict
        ``{"pitch": b_p, "yaw": b_y}``: the axis gains the hold loops are tuned for
        (``testbed.pitch_gain``/``yaw_gain``; auto: the model's), rad/s² per V.

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> scn = load_scenario("experiment1")
    >>> plant = HoverPlant(scn["testbed"], 0.01)
    >>> round(plant.ks, 3)
    0.1
    """

    def __init__(self, tb, Ts, x0=None, model=None):
        import mujoco
        self._mj_step = mujoco.mj_step
        self.model = compile_model(tb, Ts, visual=False) if model is None else model
        self._tb, self._scene = tb, None
        # NaN/inf must end the run, not be silently reset to the initial state; the encoders
        # are read from qpos at the sample instant, so MuJoCo's sensor stage (a few per cent
        # of a step) is skipped: it only fills data.sensordata, never the physics
        off = mujoco.mjtDisableBit
        self.model.opt.disableflags |= int(off.mjDSBL_AUTORESET) | int(off.mjDSBL_SENSOR)
        self._free, self._stops = _constraint_free(self.model)
        self.nstep = steps_per_sample(self.model.opt.timestep, Ts)
        self.Ts = float(Ts)
        gains = axis_gains(self.model)
        self.roll_gain = gains["roll"]
        scale = tb["target_ks"] / self.roll_gain if tb["mixer_scale"] == "auto" \
            else tb["mixer_scale"]
        self.mixer = Mixer(scale, tb["bias_voltage"])
        self.ks = self.mixer.scale * self.roll_gain
        self.dead_zone, self.saturation = tb["dead_zone"], tb["saturation"]
        self.counts = tb["encoder_counts"]
        self.roll_range = math.radians(tb["roll_range"])
        self._qadr = {name: int(self.model.jnt_qposadr[self.model.joint(name).id])
                      for name in JOINTS if _has_joint(self.model, name)}
        self._roll_q = self._qadr["roll"]
        self._roll_v = int(self.model.jnt_dofadr[self.model.joint("roll").id])
        w = tb["hold_bandwidth"]
        # the axis gains b the hold loops are tuned for: the model's, or a stored calibration
        self.hold_gains = {axis: gains[axis] if tb[f"{axis}_gain"] == "auto"
                           else tb[f"{axis}_gain"] for axis in ("pitch", "yaw") if axis in gains}
        # critically damped PD on the encoder angle: kp = ω²/b, kd = 2ω/b
        self._hold = {axis: (self._qadr[axis], w * w / b, 2 * w / b)
                      for axis, b in self.hold_gains.items()}
        self._setpoints = {axis: hr.setpoint_arrays(tb[f"{axis}_steps"])
                           for axis in ("pitch", "yaw")}
        hold = {axis: self._hold.get(axis, (-1, 0.0, 0.0)) for axis in ("pitch", "yaw")}
        self.hover = hr.Hover(float(self.counts), float(self.mixer.scale),
                                float(self.mixer.bias), float(self.dead_zone),
                                float(self.saturation), self.Ts, float(self.roll_range),
                                self._roll_q, self._roll_v, int(hold["pitch"][0]),
                                float(hold["pitch"][1]), float(hold["pitch"][2]),
                                int(hold["yaw"][0]), float(hold["yaw"][1]),
                                float(hold["yaw"][2]), int(self.nstep),
                                *self._setpoints["pitch"], *self._setpoints["yaw"])
        self._start(x0)

    def _start(self, x0):
        """A fresh ``MjData`` at (roll, roll rate) = ``x0`` (default level, at rest)."""
        import mujoco
        self.data = mujoco.MjData(self.model)
        self._k = 0
        if x0 is not None:
            x0 = np.asarray(x0, dtype=float).reshape(-1)
            if x0.size != 2:
                raise TestbedError(f"plant.x0: the test-bed takes (roll, roll rate), "
                                   f"got {x0.size} entries")
            self.data.qpos[self._roll_q], self.data.qvel[self._roll_v] = x0
        # live counters MuJoCo increments when it finds NaN/inf in any joint (checked each step)
        self._bad = {name: self.data.warning[int(getattr(mujoco.mjtWarning, f"mjWARN_BAD{name}"))]
                     for name in ("QPOS", "QVEL", "QACC")}
        mujoco.mj_forward(self.model, self.data)
        self.hover_state = self.new_state(1)
        self.bind(self.hover_state, 0)
        self._y, self._y_s = np.zeros(1), np.zeros(1)

    def twin(self, x0: np.typing.ArrayLike | None = None) -> HoverPlant:
        """Another Hover of the same ``[testbed]`` section: the compiled model and every
        constant shared, its own ``MjData`` at (roll, roll rate) = ``x0`` -- the same plant
        as ``HoverPlant(tb, Ts, x0)``, without compiling the model again (a batch's members).

        Examples
        --------
        >>> from etpc.scenario import load_scenario
        >>> plant = HoverPlant(load_scenario("experiment1")["testbed"], 0.01)
        >>> other = plant.twin([0.1, 0.0])
        >>> other.model is plant.model, float(other.state[0]), float(plant.state[0])
        (True, 0.1, 0.0)
        """
        other = copy.copy(self)
        other._scene = None
        other._start(x0)
        return other

    def new_state(self, batch: int, steps: int = 0):
        """A :class:`testbed.hover_rules.HoverState` for ``batch`` instances (filled by
        :meth:`bind`), logging the telemetry of ``steps`` samples (0: none)."""
        return hr.HoverState(np.zeros((batch, 2)), np.zeros((batch, 4)),
                               np.zeros((batch, steps, 4)), np.zeros((batch, steps, 3)))

    def bind(self, hover_state, b):
        """Make row b of ``hover_state`` this plant's: encoders as they read now, and the
        voltages of a zero command."""
        qpos = self.data.qpos
        for i, axis in enumerate(("pitch", "yaw")):
            if axis in self._hold:
                hover_state.last_enc[b, i] = quantize(qpos[self._hold[axis][0]], self.counts)
        hover_state.applied[b] = [motor_voltage(v, self.dead_zone, self.saturation)
                                  for v in self.mixer.voltages(0.0, 0.0, 0.0)]

    @property
    def state(self):
        """(roll, roll rate), the state of (36), rad and rad/s."""
        return np.array([self.data.qpos[self._roll_q], self.data.qvel[self._roll_v]])

    def output(self):
        """(y_k, y_s,k): roll as the encoder reports it, and the true roll (rad)."""
        _loop().hover_output(self.hover, self.data.qpos, self._y, self._y_s)
        _loop().hover_record(self.hover, self.hover_state, 0, self._k, self.data.qpos)
        return self._y.copy(), self._y_s.copy()

    def advance(self, u_applied, w):
        """Hold the voltages of command ``u_applied + w`` (V) over one sample."""
        u = float(np.ravel(u_applied)[0]) + float(np.ravel(w)[0])
        _loop().hover_command(self.hover, self.hover_state, 0, self._k, self.data.qpos, u,
                           self.data.ctrl)
        self._mj_step(self.model, self.data, self.nstep)
        self._k += 1

    def keep_telemetry(self, steps: int) -> None:
        """Log the telemetry of the next ``steps`` samples of a run not yet started
        (:meth:`attach_telemetry` adds it to the run's log)."""
        if self._k:
            raise RuntimeError("keep_telemetry: the run has started")
        self.hover_state = self.new_state(1, steps)
        self.bind(self.hover_state, 0)

    def attach_telemetry(self, result, hover_state=None, b: int = 0) -> None:
        """Add the logged telemetry to ``result.log`` for the samples it holds: ``motors``
        (N, 4), the voltages acted on over the sample before k (V), and ``joints`` (N, 3),
        yaw, pitch, roll at k (rad); row b of ``hover_state`` (default: this plant's)."""
        hs = self.hover_state if hover_state is None else hover_state
        n = len(result.log["k"])
        result.log["motors"] = hs.motors[b, :n].copy()
        result.log["joints"] = hs.joints[b, :n].copy()

    def addresses(self):
        """What :func:`testbed.loop.run_hover` needs of this plant's MuJoCo objects."""
        d = self.data
        return (_mj_step_address(), self.model._address, self._free._address, d._address,
                d.qpos, d.qvel, d.ctrl, self._stops)

    def run_samples(self, kernel_args, w, r, bound, k0, k1, b=0, hover_state=None):
        """Samples k0..k1−1 in the compiled loop (row b of the kernel's tuples); returns the
        stop reason, or None."""
        # A single run takes the ahead-of-time compiled loop (no numba runtime to load); a
        # batch's members run on threads, and only numba's dispatcher releases the GIL.
        hs = self.hover_state if hover_state is None else hover_state
        run = _RUN_HOVER if hover_state is None else _loop().run_hover
        with _stage_timers_off():
            run(*kernel_args, self.hover, hs, b, *self.addresses(), w, r, float(bound), k0, k1,
                np.zeros((2, 1)))
        acc = kernel_args[-1]
        self._k = int(acc.k_done[b])
        if not acc.stop[b]:
            return None
        why = self.check(bound) or "the physics state is not finite"
        return f"t = {int(acc.k_done[b]) * self.Ts:.2f} s: {why}"

    def check(self, bound):
        """None while the physics is finite and roll inside its range; else the reason."""
        d = self.data
        roll, rate = d.qpos[self._roll_q], d.qvel[self._roll_v]
        bad = [name.lower() for name, warning in self._bad.items() if warning.number]
        if bad or not (math.isfinite(roll) and math.isfinite(rate)):
            where = f" (MuJoCo found NaN, inf or a huge value in {', '.join(bad)})" if bad else ""
            return f"the physics state is not finite{where}"
        if abs(roll) > self.roll_range:
            return (f"roll {math.degrees(roll):+.1f} deg left the mechanical range "
                    f"±{math.degrees(self.roll_range):g} deg")
        if max(abs(roll), abs(rate)) > bound:
            return f"plant state left the divergence bound {bound:g}"
        return None

    def encoders(self):
        """The three encoder counts (yaw, pitch, roll) as the hardware reports them (0 if
        locked)."""
        qpos = self.data.qpos
        return [encoder_count(qpos[self._qadr[j]], self.counts) if j in self._qadr else 0
                for j in JOINTS]

    def telemetry(self):
        """What the hardware would show at this instant.

        Returns
        -------
        dict
            ``{"motors": [V_front, V_back, V_left, V_right]}`` -- the voltages the motors act on
            over the current sample (after dead zone and saturation), V -- and
            ``{"joints": [yaw, pitch, roll]}``, the true joint angles in rad (0 for a locked
            joint).
        """
        qpos = self.data.qpos
        return {"motors": [float(v) for v in self.hover_state.applied[0]],
                "joints": [float(qpos[self._qadr[j]]) if j in self._qadr else 0.0
                           for j in JOINTS]}

    def scene(self):
        """The Hover for Foxglove's 3-D panel (:func:`testbed.scene3d.hover_scene`): the
        recorder writes it as ``/scene`` and the joint angles of :meth:`telemetry` as ``/tf``."""
        from .scene3d import hover_scene
        return hover_scene(self.scene_model)

    @property
    def scene_model(self) -> mujoco.MjModel:
        """The whole MJCF, visual geoms, cameras, lights and ghost included, for drawing
        (compiled from the same ``[testbed]`` section on first use)."""
        if self._scene is None:
            import mujoco
            model = compile_model(self._tb, self.Ts)
            if model.nq != self.model.nq or model.nv != self.model.nv:
                raise TestbedError("testbed.model: the drawn model and the physics model "
                                   "have different joints")
            self._scene = (model, mujoco.MjData(model))
        return self._scene[0]

    def scene_data(self) -> mujoco.MjData:
        """The ``MjData`` of :attr:`scene_model` posed as the plant is now (joint angles
        and rates copied, positions computed); its mocap ghost is the caller's to pose."""
        import mujoco
        model = self.scene_model
        data = self._scene[1]
        data.qpos[:] = self.data.qpos
        data.qvel[:] = self.data.qvel
        data.time = self.data.time
        mujoco.mj_kinematics(model, data)
        return data


def _constraint_free(model):
    """``(free, stops)`` for :func:`testbed.loop.step_model`: a copy of ``model`` with
    MuJoCo's constraints switched off, and a row (qpos address, lower, upper, margin) per
    limited joint.

    The Hover's stops are joint limits, and MuJoCo makes their constraint rows only while a
    joint is within its margin of a stop; away from the stops a step makes no row at all, and
    the constraint stage (counting, instantiating, islands) is a tenth of the step for nothing.
    So the loop steps ``free`` there: with no row the result is the same number for number
    (tests/test_testbed_plant.py). When anything else could make a row (dry friction,
    contacts, equalities, tendons, flexes, ball joints) ``free`` is ``model`` itself.
    """
    import mujoco
    off = mujoco.mjtDisableBit
    flags = model.opt.disableflags
    rows_besides_stops = (
        flags & off.mjDSBL_CONSTRAINT or (model.ngeom and not flags & off.mjDSBL_CONTACT)
        or model.neq or model.ntendon or model.nflex or np.any(model.dof_frictionloss))
    limited = [] if flags & off.mjDSBL_LIMIT else np.flatnonzero(model.jnt_limited)
    sliding = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    if rows_besides_stops or any(int(model.jnt_type[j]) not in sliding for j in limited):
        return model, np.zeros((0, 4))
    stops = np.array([[model.jnt_qposadr[j], *model.jnt_range[j], model.jnt_margin[j]]
                      for j in limited], dtype=float).reshape(-1, 4)
    free = copy.copy(model)
    free.opt.disableflags |= int(off.mjDSBL_CONSTRAINT)
    return free, stops


@functools.cache
def _libmujoco():
    """The MuJoCo library the bindings loaded (``dlopen`` of a loaded file returns it)."""
    import mujoco
    names = ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")
    folder = os.path.dirname(mujoco.__file__)
    paths = [p for name in names for p in glob.glob(os.path.join(folder, name))]
    if not paths:
        raise TestbedError(f"testbed: the MuJoCo library was not found in {folder}")
    return ctypes.CDLL(paths[0])


def _mj_step_address():
    """Address of ``mj_step`` in the MuJoCo library the bindings loaded."""
    return ctypes.cast(_libmujoco().mj_step, ctypes.c_void_p).value


_timers_lock = threading.Lock()
_timers = {"users": 0, "saved": None}


@contextlib.contextmanager
def _stage_timers_off():
    """Run the compiled loop without MuJoCo's stage timers.

    The Python bindings install a time callback (``mjcb_time``) so that ``MjData.timer``
    profiles each stage of ``mj_step``; it reads the clock about a dozen times per step, about
    a fifth of a step of this small model (docs/testbed.md). The timers feed only
    ``MjData.timer``, never the physics, so a run is the same number for number without them.
    The callback is process-wide: it is cleared while any compiled run is in progress (a
    batch's threads share one count) and put back when the last one ends.
    """
    slot = ctypes.c_void_p.in_dll(_libmujoco(), "mjcb_time")
    with _timers_lock:
        if not _timers["users"]:
            _timers["saved"] = slot.value
            slot.value = None
        _timers["users"] += 1
    try:
        yield
    finally:
        with _timers_lock:
            _timers["users"] -= 1
            if not _timers["users"]:
                slot.value = _timers["saved"]
