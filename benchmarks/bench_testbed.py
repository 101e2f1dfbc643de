"""Real-time factor of the MuJoCo test-bed, against a bare ``mj_step`` loop in the same run.

Baseline: a bare Python loop calling ``mujoco.mj_step(model, data)`` once per 1 ms step over
the original ``models/scene.xml`` (timestep forced to 1 ms) for the same simulated time.
Measured: one ``experiment1`` run (``proposed``) through :func:`simulate_testbed` (default
physics timestep, compiled loop), and a batch of seeds through ``simulate_testbed_batch`` on
one thread (aggregate real-time factor per core); and, as whole processes (start-up included),
``etpc testbed experiment1 --set controller.kind=proposed --set run.duration=1200 --json``
against the bare loop script for the same 1200 s. Targets: single >= 1000x real time and >= 2x
the baseline; batched >= 2000x per core. Each figure is the best of ``repeats`` runs (the
machine is shared).

Two more figures tell where the time goes: the physics floor, the test-bed's own physics
alone (the motor voltages of one run replayed on fresh Hovers of the batch's size, stepped
from compiled code as the loop steps them, nothing else), and the share of that floor the
batch reaches. ``_cpu`` figures
divide by the process's CPU time instead of the wall time: on a shared machine they move less
(other processes' time is not counted), so they are the ones to compare between runs.

Run: ``python benchmarks/bench_testbed.py [--duration S]``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numba
import numpy as np

from etpc.scenario import load_scenario
from etpc.testbed.batch import simulate_testbed_batch
from etpc.testbed.experiments import simulate_testbed
from etpc.testbed.loop import _mj_step, step_model
from etpc.testbed.model import MODELS_DIR
from etpc.testbed.plant import HoverPlant, _stage_timers_off


def _timed(func):
    """(wall, CPU) seconds of ``func()``."""
    start, start_cpu = time.perf_counter(), time.process_time()
    func()
    return time.perf_counter() - start, time.process_time() - start_cpu


def _best(funcs, repeats):
    """{name: (wall, CPU)} of each ``funcs[name]()``, each the least of ``repeats`` calls;
    the calls alternate, so that every figure gets the same spells of a shared machine."""
    times = {name: [] for name in funcs}
    for _ in range(repeats):
        for name, func in funcs.items():
            times[name].append(_timed(func))
    return {name: (min(t[0] for t in ts), min(t[1] for t in ts)) for name, ts in times.items()}


@numba.njit(nogil=True)
def _replay(fn, model, free, stops, data, qpos, ctrl, volts, nstep):
    for k in range(volts.shape[0]):
        for i in range(volts.shape[1]):
            ctrl[i] = volts[k, i]
        for _ in range(nstep):
            _mj_step(fn, step_model(model, free, stops, qpos), data)


def physics_floor(scn, copies):
    """A function running the physics of ``copies`` runs of ``scn`` alone: the motor voltages
    of one ``simulate_testbed`` run replayed on fresh Hovers, stepped as the compiled loop
    steps them (:func:`testbed.loop.step_model`), without controller, links, adapter or log.
    Returns the function and the simulated seconds it covers."""
    run = simulate_testbed(scn, "proposed")
    volts = np.ascontiguousarray(run.log["motors"][1:])    # row k + 1: the volts over sample k
    import mujoco
    plant = HoverPlant(scn["testbed"], scn["plant"]["Ts"])
    hovers = [plant.twin() for _ in range(copies)]

    def replay_one(hover, rows):
        fn, model, free, data, qpos, _, ctrl, stops = hover.addresses()
        _replay(fn, model, free, stops, data, qpos, ctrl, rows, hover.nstep)

    replay_one(plant, volts[:2])                                          # compile

    def replay():
        for hover in hovers:
            mujoco.mj_resetData(hover.model, hover.data)
        with _stage_timers_off():
            for hover in hovers:
                replay_one(hover, volts)
    return replay, copies * len(volts) * plant.Ts


def bare_mj_step(duration):
    """A function running a bare Python ``mj_step`` loop over scene.xml at 1 ms for
    ``duration`` s (the model loaded once, outside it)."""
    import mujoco
    model = mujoco.MjModel.from_xml_path(str(MODELS_DIR / "scene.xml"))
    model.opt.timestep = 0.001
    data = mujoco.MjData(model)
    step = mujoco.mj_step

    def run():
        for _ in range(int(round(duration / 0.001))):
            step(model, data)
    return run


BARE = """
import sys, mujoco
m = mujoco.MjModel.from_xml_path(sys.argv[1]); m.opt.timestep = 0.001
d = mujoco.MjData(m)
for _ in range(int(round(float(sys.argv[2]) / 0.001))):
    mujoco.mj_step(m, d)
"""


def _bytecode():
    """Compile etpc's modules to bytecode, as an installed package has them (pip compiles at
    install; MuJoCo's and numpy's are). With ``PYTHONDONTWRITEBYTECODE`` set, an editable
    checkout would otherwise compile about 60 modules from source in every process (about
    0.15 s), which the bare loop does not."""
    import compileall

    import etpc
    import etpc.design
    import etpc.testbed
    for package in (etpc, etpc.design, etpc.testbed):
        for folder in package.__path__:
            compileall.compile_dir(folder, quiet=1)


def processes(duration, repeats=3):
    """Wall seconds of two whole processes for ``duration`` simulated s, each the best of
    ``repeats`` (alternating): ``etpc testbed experiment1 --set controller.kind=proposed
    --json`` and the bare loop script (after one short run of each, and with etpc's modules
    compiled to bytecode)."""
    _bytecode()

    def timed(cmd):
        start = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        return time.perf_counter() - start
    _pair(timed, 1.0)  # builds what a first run builds (the compiled loop and CSV writer)
    pairs = [_pair(timed, duration) for _ in range(repeats)]
    return min(p[0] for p in pairs), min(p[1] for p in pairs)


def _pair(timed, duration):
    etpc = timed([sys.executable, "-m", "etpc", "testbed", "experiment1",
                  "--set", "controller.kind=proposed", "--set", f"run.duration={duration}",
                  "--json"])
    bare = timed([sys.executable, "-c", BARE, str(MODELS_DIR / "scene.xml"), str(duration)])
    return etpc, bare


def measure(repeats=3, duration=60.0, batch=16, process_duration=1200.0):
    """Return the figures as a dict (name -> number)."""
    over = [("controller.kind", "proposed"), ("run.duration", str(duration))]
    scn = load_scenario("experiment1", over)
    simulate_testbed(load_scenario("experiment1", [("run.duration", "1")]), "proposed")  # warm
    seeds = [load_scenario("experiment1", over + [("run.seed", str(s))]) for s in range(batch)]
    simulate_testbed_batch(seeds[:2], "proposed", threads=1)                  # warm
    floor, floor_s = physics_floor(scn, batch)
    best = _best({"bare": bare_mj_step(duration), "floor": floor,
                  "single": lambda: simulate_testbed(scn, "proposed"),
                  "batch": lambda: simulate_testbed_batch(seeds, "proposed", threads=1)},
                 repeats)
    t_bare = best["bare"][0]
    (t_floor, c_floor), (t_single, c_single), (t_batch, c_batch) = (
        best["floor"], best["single"], best["batch"])
    etpc_process, bare_process = processes(process_duration, repeats)
    return {"process_etpc_testbed_1200s_s": etpc_process,
            "process_bare_mj_step_1200s_s": bare_process,
            "process_speedup_over_bare_mj_step": bare_process / etpc_process,
            "bare_mj_step_1ms_realtime_factor": duration / t_bare,
            "physics_floor_realtime_factor": floor_s / t_floor,
            "physics_floor_realtime_factor_cpu": floor_s / c_floor,
            "testbed_realtime_factor": duration / t_single,
            "testbed_realtime_factor_cpu": duration / c_single,
            "testbed_speedup_over_bare_mj_step": t_bare / t_single,
            "testbed_batch_realtime_factor_per_core": batch * duration / t_batch,
            "testbed_batch_realtime_factor_per_core_cpu": batch * duration / c_batch,
            "testbed_batch_speedup_over_bare_mj_step": batch * t_bare / t_batch,
            "testbed_batch_share_of_physics_floor_cpu": c_floor / floor_s * batch * duration
                                                         / c_batch,
            "physics_timestep_ms": 1e3 * scn["testbed"]["physics_timestep"]}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--process-duration", type=float, default=1200.0)
    args = ap.parse_args()
    for name, value in measure(args.repeats, args.duration,
                               process_duration=args.process_duration).items():
        print(f"{name:44s} {value:10.2f}")
