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

import math

import numpy as np

from .model import TestbedError, compile_model, steps_per_sample

__all__ = ["motor_voltage", "encoder_count", "quantize", "Mixer", "axis_gains", "HoverPlant",
           "MOTORS", "JOINTS"]

MOTORS = ("front", "back", "left", "right")
JOINTS = ("yaw", "pitch", "roll")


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
    if -dead_zone < v < dead_zone:
        return 0.0
    return saturation if v > saturation else (-saturation if v < -saturation else v)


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
    return encoder_count(angle, counts) * (2.0 * math.pi / counts)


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
        b, half_roll, half_pitch, quarter_yaw = self.bias, 0.5 * self.scale * u, 0.5 * pitch, \
            0.25 * yaw
        return (b + half_pitch - quarter_yaw, b - half_pitch - quarter_yaw,
                b - half_roll + quarter_yaw, b + half_roll + quarter_yaw)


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
        An already compiled model (default: :func:`testbed.model.compile_model`).

    Attributes
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
        For rendering; the loop never touches them.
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
        self.model = compile_model(tb, Ts) if model is None else model
        self.data = mujoco.MjData(self.model)
        # NaN/inf must end the run, not be silently reset to the initial state.
        self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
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
        self._setpoints = {axis: [(t, math.radians(deg)) for t, deg in tb[f"{axis}_steps"]]
                           for axis in self._hold}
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
        self._last_enc = {axis: quantize(self.data.qpos[adr], self.counts)
                          for axis, (adr, _, _) in self._hold.items()}
        self._applied = [motor_voltage(v, self.dead_zone, self.saturation)
                         for v in self.mixer.voltages(0.0, 0.0, 0.0)]

    @property
    def state(self):
        """(roll, roll rate), the state of (36), rad and rad/s."""
        return np.array([self.data.qpos[self._roll_q], self.data.qvel[self._roll_v]])

    def output(self):
        """(y_k, y_s,k): roll as the encoder reports it, and the true roll (rad)."""
        roll = self.data.qpos[self._roll_q]
        return np.array([quantize(roll, self.counts)]), np.array([roll])

    def advance(self, u_applied, w):
        """Hold the voltages of command ``u_applied + w`` (V) over one sample."""
        cmd = {}
        qpos, last = self.data.qpos, self._last_enc
        for axis, (adr, kp, kd) in self._hold.items():
            angle = quantize(qpos[adr], self.counts)
            cmd[axis] = kp * (self.setpoint(axis) - angle) - kd * (angle - last[axis]) / self.Ts
            last[axis] = angle
        self._k += 1
        volts = self.mixer.voltages(float(u_applied[0]) + float(w[0]), cmd.get("pitch", 0.0),
                                    cmd.get("yaw", 0.0))
        dz, sat = self.dead_zone, self.saturation
        self._applied = [motor_voltage(v, dz, sat) for v in volts]
        self.data.ctrl[:] = self._applied
        self._mj_step(self.model, self.data, self.nstep)

    def setpoint(self, axis: str) -> float:
        """Set-point of the ``"pitch"`` or ``"yaw"`` loop over the current sample, rad."""
        t, value = self._k * self.Ts, 0.0
        for start, target in self._setpoints[axis]:
            if t >= start - 1e-12:
                value = target
        return value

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
        return {"motors": list(self._applied),
                "joints": [float(qpos[self._qadr[j]]) if j in self._qadr else 0.0
                           for j in JOINTS]}
