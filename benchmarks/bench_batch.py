"""Scalar and batched closed-loop speed on Example 2. Targets: batched >= 5 M samples/s on one
core at batch 1000 (the scalar figure is bench_controller.py's).

Controller-samples per second of the ``proposed`` controller on Example 2 (60 s = 6,000 samples
per run): the scalar loop (:func:`etpc.runner.simulate_scenario`, one seed after the other) and
the batched loop (:func:`etpc.batch.simulate_batch`, 1,000 seeds at once), both end to end:
building the links and disturbances of every seed and summarising every run included.
``*_per_cpu_s`` divide by the process's CPU time instead of wall time: on a shared machine that
is the rate of one core. Run: ``python benchmarks/bench_batch.py`` (one process, one thread).
"""

from __future__ import annotations

import time

from etpc.batch import simulate_batch, with_seed
from etpc.runner import simulate_scenario
from etpc.scenario import load_scenario


def _timed(run):
    """(wall seconds, CPU seconds) of ``run()``."""
    wall, cpu = time.perf_counter(), time.process_time()
    run()
    return time.perf_counter() - wall, time.process_time() - cpu


def measure(batch=1000, duration=60.0, scalar_seeds=3):
    """Return the figures as a dict (name -> number)."""
    scn = load_scenario("example2", [("controller.kind", "proposed"),
                                     ("run.duration", str(duration))])
    steps = int(round(duration / scn["plant"]["Ts"]))

    def scalar():
        for seed in range(scalar_seeds):
            simulate_scenario(with_seed(scn, seed), "proposed", keep_log=False)

    simulate_batch(scn, "proposed", [0])   # load the compiled code before timing
    wall_s, cpu_s = _timed(scalar)
    wall_b, cpu_b = _timed(lambda: simulate_batch(scn, "proposed", range(batch)))
    scalar_samples, batch_samples = scalar_seeds * steps, batch * steps
    return {"scalar_samples_per_s": scalar_samples / wall_s,
            "scalar_samples_per_cpu_s": scalar_samples / cpu_s,
            "batch_samples_per_s": batch_samples / wall_b,
            "batch_samples_per_cpu_s": batch_samples / cpu_b,
            "batch_size": batch,
            "batch_seconds": wall_b,
            "batch_speedup": (batch_samples / cpu_b) / (scalar_samples / cpu_s)}


if __name__ == "__main__":
    for name, value in measure().items():
        print(f"{name:24s} {value:,.6g}")
