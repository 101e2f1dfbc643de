"""Finding, editing and compiling the MJCF of the 3-DOF Hover (``models/``).

The scenario's ``[testbed]`` section sets the physical constants (K_f, K_t, l, J_r, J_p, J_y,
the moving mass; defaults: the published values), the parameters nobody publishes (damping,
dry friction, motor time constant, centre-of-mass offset), the physics timestep and which of
pitch/yaw are locked; they are applied to the MJCF with ``mujoco.MjSpec`` before compiling,
so the file on disk stays the documented default.

J_y is split between the frame (its ``I_zz`` as in the file, 0.088 kg m² by default) and the
yaw link (the rest): a flat frame's ``I_zz`` is ``I_xx + I_yy``, MuJoCo's triangle limit, so a
frame holding all of J_y could not take a larger J_y.
"""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import mujoco

__all__ = ["TestbedError", "MujocoWarning", "MODELS_DIR", "model_path", "steps_per_sample",
           "check_inertia", "compile_model", "route_mujoco_warnings", "import_headless"]

# testbed/models is a link to the top-level models/ folder, so the MJCF is found the same way
# from a clone, an editable install and a wheel (setuptools copies through the link).
MODELS_DIR = Path(__file__).parent / "models"


class TestbedError(ValueError):
    """A test-bed setting or model that cannot be used; the message names it."""

    __test__ = False  # for pytest: the name starts with "Test" but this is not a test class


class MujocoWarning(RuntimeWarning):
    """A warning of the MuJoCo engine (e.g. an unstable simulation), issued through Python's
    :mod:`warnings` instead of MuJoCo's ``MUJOCO_LOG.TXT`` in the current folder."""


def _mujoco_warning(message: str) -> None:
    warnings.warn(f"MuJoCo: {message}", MujocoWarning, stacklevel=2)


def route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings to :mod:`warnings` (category :class:`MujocoWarning`).

    Without a user handler MuJoCo appends each warning to ``MUJOCO_LOG.TXT`` in the current
    folder, a file no command announces. The handler is global to the process (MuJoCo keeps
    one), so installing it again is harmless; :func:`compile_model` does it.
    """
    import mujoco
    mujoco.set_mju_user_warning(_mujoco_warning)


def import_headless() -> None:
    """Import MuJoCo without an OpenGL backend, for a command that renders nothing.

    ``import mujoco`` loads the windowing library of its default renderer (GLFW, whose loader
    also starts a Python subprocess to read the library's version): 0.1-0.3 s of a command
    that only steps physics. When MuJoCo is not yet imported and ``MUJOCO_GL`` is unset, it
    is imported with ``MUJOCO_GL=disable`` and the variable removed again, so that child
    processes and later rendering in this process (:func:`testbed.render.gl_backend` picks
    its own backend) are unaffected. A ``MUJOCO_GL`` the user set is left to MuJoCo.
    """
    if "mujoco" in sys.modules or "MUJOCO_GL" in os.environ:
        return
    os.environ["MUJOCO_GL"] = "disable"
    try:
        import mujoco  # noqa: F401
    finally:
        del os.environ["MUJOCO_GL"]


def model_path(tb: dict, visual: bool = True) -> Path:
    """The MJCF file of a ``[testbed]`` section (``model = ""``: the built-in scene; for the
    physics alone, ``visual=False``, the Hover it includes, ``hover3dof.xml``: the scene adds
    only the lab, lights, a camera and the set-point ghost)."""
    if tb["model"]:
        return Path(tb["model"])
    return MODELS_DIR / ("scene.xml" if visual else "hover3dof.xml")


def steps_per_sample(timestep, Ts):
    """Physics steps per sample; refuses a timestep that does not divide ``Ts``.

    Parameters
    ----------
    timestep : float
        MuJoCo timestep, s.
    Ts : float
        Sampling period of the controller, s.

    Returns
    -------
    int
        ``Ts / timestep``, a whole number >= 1.

    Examples
    --------
    >>> steps_per_sample(0.001, 0.01)
    10
    """
    n = round(Ts / timestep)
    if n < 1 or abs(n * timestep - Ts) > 1e-9 * Ts:
        raise TestbedError(
            f"testbed.physics_timestep: {timestep:g} s does not divide plant.Ts = {Ts:g} s; "
            f"the commanded voltages are held over whole physics steps (ZOH), so MuJoCo "
            f"cannot hold this rate (use e.g. {Ts / max(1, round(Ts / timestep)):g} s)")
    return n


def check_inertia(roll: float, pitch: float, yaw: float, frame_zz: float) -> None:
    """Refuse inertias the MJCF cannot hold, naming the ``testbed`` keys.

    Parameters
    ----------
    roll, pitch, yaw : float
        ``testbed.roll_inertia``, ``pitch_inertia``, ``yaw_inertia``, kg m².
    frame_zz : float
        The frame's own share of J_y (its ``I_zz`` in the MJCF), kg m².

    Examples
    --------
    >>> check_inertia(0.0552, 0.0552, 0.110, 0.088)
    >>> try:
    ...     check_inertia(0.02, 0.0552, 0.110, 0.088)
    ... except TestbedError as exc:
    ...     print(str(exc)[:44])
    testbed.roll_inertia, testbed.pitch_inertia:
    """
    moments = (roll, pitch, frame_zz)
    if any(2 * m > sum(moments) * (1 + 1e-9) for m in moments):
        raise TestbedError(
            f"testbed.roll_inertia, testbed.pitch_inertia: the frame's principal moments "
            f"({roll:g}, {pitch:g}, {frame_zz:g}) kg m^2 break the triangle inequality (each at "
            f"most the sum of the other two; {frame_zz:g} is the frame's share of J_y in the MJCF)")
    if yaw <= frame_zz:
        raise TestbedError(f"testbed.yaw_inertia: must exceed the frame's own share of J_y in "
                           f"the MJCF ({frame_zz:g} kg m^2), got {yaw:g}")


def _set_physics(spec, tb, path):
    """The physical constants of ``tb`` into the spec (rotor sites keep their directions)."""
    import numpy as np
    frame, yaw_link = spec.body("frame"), spec.body("yaw_link")
    actuators = [spec.actuator(name) for name in ("front", "back", "left", "right")]
    sites = [spec.site(name) for name in ("front", "back", "left", "right")]
    if None in (yaw_link, *sites):
        raise TestbedError(f"testbed.model: {path}: needs a body 'yaw_link' and sites front, "
                           f"back, left, right (the rotor axes)")
    frame_zz = float(frame.inertia[2])
    check_inertia(tb["roll_inertia"], tb["pitch_inertia"], tb["yaw_inertia"], frame_zz)
    frame.mass = tb["mass"]
    frame.inertia = [tb["roll_inertia"], tb["pitch_inertia"], frame_zz]
    yaw_link.inertia = [tb["yaw_inertia"] - frame_zz] * 3
    for act, site in zip(actuators, sites):
        sign = 1.0 if act.gear[5] >= 0 else -1.0       # front/back negative (models/README.md)
        act.gear[2] = tb["thrust_constant"]
        act.gear[5] = sign * tb["torque_constant"]
        direction = np.asarray(site.pos, dtype=float)
        site.pos = direction / np.linalg.norm(direction) * tb["arm_length"]


def _physics_only(spec):
    """Leave out of ``spec`` what only drawing uses, so that ``mj_step`` does not pay for it:
    geoms that collide with nothing (MuJoCo's ``discardvisual``, which keeps the inertia they
    would give), materials, textures, cameras, lights and the set-point ghost (the mocap
    body ``setpoint``). The dynamics are the same number for number (tests/test_testbed_plant.py).
    """
    spec.compiler.discardvisual = True
    for item in [*spec.cameras, *spec.lights]:
        spec.delete(item)
    ghost = spec.body("setpoint")
    if ghost is not None and ghost.mocap:
        spec.delete(ghost)


def compile_model(tb: dict, Ts: float, visual: bool = True) -> mujoco.MjModel:
    """Load the MJCF named by ``tb``, apply its parameters and compile it.

    Parameters
    ----------
    tb : dict
        The validated ``[testbed]`` section of a scenario.
    Ts : float
        Sampling period (the timestep must divide it).
    visual : bool
        Keep what only drawing uses (geoms that collide with nothing, cameras, lights, the
        set-point ghost). ``False`` gives the physics model the test-bed steps: the same
        dynamics, bit for bit, for about a tenth less time per step.

    Returns
    -------
    mujoco.MjModel

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> tb = load_scenario("experiment1")["testbed"]
    >>> compile_model(tb, 0.01).ngeom, compile_model(tb, 0.01, visual=False).ngeom
    (22, 0)

    Raises
    ------
    TestbedError
        The file cannot be read or compiled (message: the file and MuJoCo's error), a joint
        or actuator the test-bed needs is missing, the inertias break the triangle inequality
        (:func:`check_inertia`), or the timestep does not divide ``Ts``.
    """
    import mujoco
    route_mujoco_warnings()
    steps_per_sample(tb["physics_timestep"], Ts)
    path = model_path(tb, visual)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        raise TestbedError(f"testbed.model: {path}: MuJoCo could not load it: "
                           f"{' '.join(str(exc).split())}") from None
    spec.option.timestep = tb["physics_timestep"]
    joints = {name: spec.joint(name) for name in ("yaw", "pitch", "roll")}
    actuators = [spec.actuator(name) for name in ("front", "back", "left", "right")]
    frame = spec.body("frame")
    if None in (*joints.values(), *actuators, frame):
        raise TestbedError(f"testbed.model: {path}: needs joints yaw, pitch, roll, a body "
                           f"'frame' and actuators front, back, left, right")
    for joint in joints.values():
        joint.damping = [tb["damping"], 0.0, 0.0]  # MuJoCo 4: polynomial coefficients
        joint.frictionloss = tb["friction"]
    for act in actuators:
        act.dynprm[0] = tb["motor_time_constant"]
    frame.ipos = [0.0, 0.0, -tb["com_offset"]]
    _set_physics(spec, tb, path)
    for axis in ("pitch", "yaw"):
        if tb[f"{axis}_mode"] == "locked":
            for sensor in [s for s in spec.sensors if s.objname == axis]:
                spec.delete(sensor)  # its encoder goes with the joint
            spec.delete(joints[axis])
    if not visual:
        _physics_only(spec)
    try:
        return spec.compile()
    except ValueError as exc:
        raise TestbedError(f"testbed.model: {path}: MuJoCo could not compile it: "
                           f"{' '.join(str(exc).split())}") from None
