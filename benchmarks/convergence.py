"""Convergence of the test-bed physics: roll error against a fine reference, per timestep and
integrator (quantisation and triggers off: the same voltages, held over 10 ms samples).

The Hover of ``experiment1`` (default ``[testbed]`` section) is driven open loop by a multisine
roll differential (peak roll ≈ 0.1-0.2 rad, the experiments' ±5° steps are 0.087 rad) around
the bias, pitch and yaw held by their local loops being off (voltages fixed). The roll at every
sample instant is compared with a run at ``--reference`` s (Euler). Prints a table (error in
rad and in encoder counts, and the physics cost per simulated second) and writes it to
``out/bench/convergence.json``.

Run: ``nice -n 10 .venv/bin/python benchmarks/convergence.py``
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import mujoco
import numpy as np

from etpc.scenario import load_scenario
from etpc.testbed.model import compile_model

STEPS = (0.001, 0.002, 0.005, 0.01)
INTEGRATORS = ("Euler", "implicitfast", "RK4")


def _voltages(duration, Ts, amplitude):
    """Front, back, left, right voltages per sample: a multisine on V_r − V_l around 2 V."""
    t = np.arange(int(round(duration / Ts))) * Ts
    diff = amplitude * (np.sin(2 * math.pi * 0.3 * t) + 0.5 * np.sin(2 * math.pi * 1.1 * t + 1)
                        + 0.3 * np.sin(2 * math.pi * 2.3 * t + 2))
    bias = 2.0
    return np.stack([np.full_like(t, bias), np.full_like(t, bias), bias - diff / 2,
                     bias + diff / 2], axis=1)


def _roll(tb, Ts, timestep, integrator, volts):
    model = compile_model({**tb, "physics_timestep": Ts}, Ts)   # compiles at any divisor
    model.opt.timestep = timestep
    model.opt.integrator = int(getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}"))
    data = mujoco.MjData(model)
    nstep = int(round(Ts / timestep))
    roll_q = int(model.jnt_qposadr[model.joint("roll").id])
    out = np.empty(len(volts))
    start = time.perf_counter()
    for k, v in enumerate(volts):
        out[k] = data.qpos[roll_q]
        data.ctrl[:] = v
        mujoco.mj_step(model, data, nstep)
    return out, time.perf_counter() - start


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--reference", type=float, default=5e-5)
    ap.add_argument("--amplitude", type=float, default=0.2, help="V of the differential")
    ap.add_argument("--out", default="out/bench/convergence.json")
    args = ap.parse_args(argv)
    scn = load_scenario("experiment1")
    tb, Ts = scn["testbed"], scn["plant"]["Ts"]
    count = 2 * math.pi / tb["encoder_counts"]
    volts = _voltages(args.duration, Ts, args.amplitude)
    ref, _ = _roll(tb, Ts, args.reference, "Euler", volts)
    rows = []
    print(f"peak roll {np.max(np.abs(ref)):.3f} rad; reference Euler {args.reference:g} s; "
          f"one encoder count = {count:.3g} rad")
    print(f"{'integrator':<13}{'timestep':>9}{'max err rad':>13}{'counts':>9}{'us/sim s':>10}")
    for integrator in INTEGRATORS:
        for dt in STEPS:
            roll, wall = _roll(tb, Ts, dt, integrator, volts)
            err = float(np.max(np.abs(roll - ref)))
            rows.append({"integrator": integrator, "timestep": dt, "max_error_rad": err,
                         "max_error_counts": err / count,
                         "wall_us_per_sim_s": 1e6 * wall / args.duration})
            print(f"{integrator:<13}{dt:>9g}{err:>13.2e}{err / count:>9.3f}"
                  f"{rows[-1]['wall_us_per_sim_s']:>10.0f}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"peak_roll": float(np.max(np.abs(ref))), "rows": rows},
                              indent=1) + "\n")


if __name__ == "__main__":
    main()
