"""Real-time factor of the MuJoCo test-bed (issue: testbed). Goal: >= 300x on one core.

Times one 60 s ``experiment1`` variant (``proposed``, no recording) end to end, and splits it:
the same loop on the linear plant (36) (the controller, links and Python loop of ``etpc``),
and MuJoCo alone (``mj_step(..., nstep)`` per sample, no Python around it). Each figure is the
best of ``repeats`` runs, because the machine is shared.
Run: ``python benchmarks/bench_testbed.py``.
"""

from __future__ import annotations

import timeit

from etpc.runner import build_run, simulate_scenario
from etpc.scenario import load_scenario
from etpc.simulate import LinearPlant
from etpc.testbed.experiments import make_plant, run_experiment


def _best(func, repeats):
    return min(timeit.repeat(func, repeat=repeats, number=1))


def measure(repeats=3):
    """Return the figures as a dict (name -> number)."""
    import mujoco
    scn = load_scenario("experiment1", [("controller.kind", "proposed")])
    duration = scn["run"]["duration"]
    t_testbed = _best(lambda: run_experiment(scn), repeats)

    def linear():
        parts = build_run(scn, "proposed")
        simulate_scenario(scn, "proposed", plant_sim=LinearPlant(parts.plant, parts.x0))

    t_linear = _best(linear, repeats)
    plant = make_plant(scn)
    steps = int(round(duration / scn["plant"]["Ts"]))

    def mujoco_only():
        for _ in range(steps):
            mujoco.mj_step(plant.model, plant.data, plant.nstep)

    t_mujoco = _best(mujoco_only, repeats)
    return {"testbed_realtime_factor": duration / t_testbed,
            "testbed_seconds_per_60s_run": t_testbed,
            "linear_loop_realtime_factor": duration / t_linear,
            "mujoco_only_realtime_factor": duration / t_mujoco,
            "physics_steps_per_sample": plant.nstep}


if __name__ == "__main__":
    for name, value in measure().items():
        print(f"{name:32s} {value:10.1f}")
