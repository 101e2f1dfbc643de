"""The ``[testbed]`` scenario section and the folder of the built-in experiments.

Imported by :mod:`etpc.scenario` (light: no MuJoCo). Every key is listed in
``docs/testbed.md``; ``etpc testbed`` reads them, ``etpc simulate`` ignores them.

``testbed.variants`` runs one scenario several times with different settings (experiment 2
compares three trigger settings): a list of tables ``{label = "...", <section> = {...}}``,
each deep-merged over the scenario and run in sequence; the runs are reported under their
labels (``label/kind`` when ``controller.kind`` lists several kinds). The override keys are
checked against the scenario schema before anything runs (:func:`testbed.experiments.variants`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from etpc.scenario import (
    Field,
    _bool,
    _choice,
    _integer,
    _number,
    _string,
    _times_values,
    register_scenario_dir,
    register_section,
)

__all__ = ["TESTBED_SECTION", "SCENARIO_DIR"]

SCENARIO_DIR = Path(__file__).parent / "scenarios"


def _scale(v):
    return v if v == "auto" else _number(0, lo_open=True)(v)


def _gain(v):
    return v if v == "auto" else _number(0, lo_open=True)(v)


def _setpoints(v):
    """[[t, deg], ...] with increasing times, scalar values."""
    out = _times_values(v)
    if any(len(np.ravel(val)) != 1 for _, val in out):
        raise ValueError
    return [[t, float(np.ravel(val)[0])] for t, val in out]


def _variants(v):
    if not isinstance(v, list):
        raise ValueError
    labels = []
    for item in v:
        if not isinstance(item, dict) or not isinstance(item.get("label"), str):
            raise ValueError
        if not item["label"] or any(not isinstance(val, dict) for key, val in item.items()
                                    if key != "label"):
            raise ValueError
        labels.append(item["label"])
    if len(set(labels)) != len(labels):
        raise ValueError
    return v


_MODE = ("\"hold\" (local time-triggered PD loop at T_s) or \"locked\" (joint removed)")

TESTBED_SECTION = {
    "model": Field(_string, "", "MJCF file of the hover scene; empty: models/scene.xml",
                   "a path to an MJCF file, or \"\""),
    "physics_timestep": Field(_number(0, lo_open=True), 0.005,
                              "MuJoCo timestep, s; must divide plant.Ts (ZOH over whole steps); "
                              "5 ms: docs/testbed.md, physics timestep",
                              "a number > 0 dividing plant.Ts"),
    "mixer_scale": Field(_scale, "auto",
                         "V_r - V_l per volt of roll command u; auto: makes the roll gain "
                         "target_ks (eq. (39)); 1: the physical differential",
                         "\"auto\" or a number > 0"),
    "target_ks": Field(_number(0, lo_open=True), 0.1,
                       "K_s of (39) that mixer_scale = auto aims at, rad/s^2 per V",
                       "a number > 0"),
    "bias_voltage": Field(_number(-10, 10), 2.0,
                          "voltage of every motor at zero command (keeps them out of the dead "
                          "zone), V", "a number in [-10, 10]"),
    "dead_zone": Field(_number(0), 0.5, "motor dead zone ±V (paper, Section 7)", "a number >= 0"),
    "saturation": Field(_number(0, lo_open=True), 10.0, "motor saturation ±V (paper, Section 7)",
                        "a number > 0"),
    "motor_time_constant": Field(_number(0), 0.05, "first-order motor lag, s (not published)",
                                 "a number >= 0"),
    "damping": Field(_number(0), 0.002, "viscous damping of each pivot hinge, N m s/rad "
                     "(not published)", "a number >= 0"),
    "friction": Field(_number(0), 0.0, "dry friction of each pivot hinge, N m (not published)",
                      "a number >= 0"),
    "com_offset": Field(_number(-0.1, 0.1), 0.0,
                        "centre of mass below the pivot, m (not published; > 0: pendulum)",
                        "a number in [-0.1, 0.1]"),
    "thrust_constant": Field(_number(0, lo_open=True), 0.1188,
                             "K_f, thrust per volt of each motor, N/V (Quanser user manual)",
                             "a number > 0"),
    "torque_constant": Field(_number(0), 0.0036,
                             "K_t, reaction torque per volt of each motor, N m/V (Quanser user "
                             "manual)", "a number >= 0"),
    "arm_length": Field(_number(0, lo_open=True), 0.197,
                        "l, pivot to rotor axis, m (Quanser user manual)", "a number > 0"),
    "roll_inertia": Field(_number(0, lo_open=True), 0.0552,
                          "J_r, kg m^2 (Quanser user manual)", "a number > 0"),
    "pitch_inertia": Field(_number(0, lo_open=True), 0.0552,
                           "J_p, kg m^2 (Quanser user manual)", "a number > 0"),
    "yaw_inertia": Field(_number(0, lo_open=True), 0.110,
                         "J_y at the level pose, kg m^2 (Quanser user manual)", "a number > 0"),
    "mass": Field(_number(0, lo_open=True), 2.85, "moving mass of the frame, kg (Quanser user "
                  "manual); acts on the dynamics only through com_offset", "a number > 0"),
    "pitch_gain": Field(_gain, "auto", "pitch acceleration per volt of V_f - V_b the pitch loop "
                        "is tuned for, rad/s^2 per V; auto: the compiled model's (calibration)",
                        "\"auto\" or a number > 0"),
    "yaw_gain": Field(_gain, "auto", "yaw acceleration per volt of V_r + V_l - V_f - V_b the yaw "
                      "loop is tuned for, rad/s^2 per V; auto: the compiled model's",
                      "\"auto\" or a number > 0"),
    "pitch_steps": Field(_setpoints, [[0.0, 0.0]], "set-point of the pitch loop, [[t, deg], ...]",
                         "a list of [time >= 0, deg], times increasing"),
    "yaw_steps": Field(_setpoints, [[0.0, 0.0]], "set-point of the yaw loop, [[t, deg], ...]",
                       "a list of [time >= 0, deg], times increasing"),
    "pitch_mode": Field(_choice("hold", "locked"), "hold", "how pitch is held", _MODE),
    "yaw_mode": Field(_choice("hold", "locked"), "hold", "how yaw is held", _MODE),
    "hold_bandwidth": Field(_number(0, lo_open=True), 4.0,
                            "natural frequency of the critically damped pitch/yaw loops, rad/s",
                            "a number > 0"),
    "roll_range": Field(_number(0, 180, lo_open=True), 37.5,
                        "mechanical roll range ±deg: the run stops when roll leaves it",
                        "a number in (0, 180]"),
    "encoder_counts": Field(_integer(1), 8192, "encoder counts per revolution (Quanser)",
                            "a whole number >= 1"),
    "video_width": Field(_integer(16), 640, "video and snapshot width, px", "a whole number >= 16"),
    "video_height": Field(_integer(16), 480, "video and snapshot height, px",
                          "a whole number >= 16"),
    "video_fps": Field(_number(0, lo_open=True), 30.0, "video frame rate, frames/s",
                       "a number > 0"),
    "ghost": Field(_bool, True, "draw the set-point ghost in videos and snapshots",
                   "true or false"),
    "video_camera": Field(_choice("front", "tracking"), "front",
                          "camera of videos and snapshots: front (fixed, on the roll axis) or "
                          "tracking (turns with yaw)", "\"front\" or \"tracking\""),
    "video_inset": Field(_bool, True, "draw a strip chart of roll against set-point in videos "
                         "and snapshots", "true or false"),
    "variants": Field(_variants, [], "runs of this scenario with overrides, reported by label",
                      "a list of tables {label = \"...\", <section> = {key = value, ...}} with "
                      "distinct labels"),
}

register_section("testbed", TESTBED_SECTION)
register_scenario_dir(SCENARIO_DIR)
