"""Scalar and batched closed-loop speed on Example 2 (issue: scale).

Controller-samples per second of the ``proposed`` controller on Example 2 (60 s = 6,000 samples
per run): the scalar loop (:func:`etpc.runner.simulate_scenario`, one seed after the other) and
the batched loop (:func:`etpc.batch.simulate_batch`, 1,000 seeds at once), both end to end:
building the links and disturbances of every seed and summarising every run included.
Run: ``python benchmarks/bench_batch.py`` (one process, one core).
"""

from __future__ import annotations

import time

from etpc.batch import simulate_batch, with_seed
from etpc.runner import simulate_scenario
from etpc.scenario import load_scenario


def measure(batch=1000, duration=60.0, scalar_seeds=3):
    """Return the figures as a dict (name -> number)."""
    scn = load_scenario("example2", [("controller.kind", "proposed"),
                                     ("run.duration", str(duration))])
    steps = int(round(duration / scn["plant"]["Ts"]))
    start = time.perf_counter()
    for seed in range(scalar_seeds):
        simulate_scenario(with_seed(scn, seed), "proposed")
    t_scalar = time.perf_counter() - start
    start = time.perf_counter()
    simulate_batch(scn, "proposed", range(batch))
    t_batch = time.perf_counter() - start
    scalar_rate = scalar_seeds * steps / t_scalar
    batch_rate = batch * steps / t_batch
    return {"scalar_samples_per_s": scalar_rate,
            "batch_samples_per_s": batch_rate,
            "batch_size": batch,
            "batch_seconds": t_batch,
            "batch_speedup": batch_rate / scalar_rate}


if __name__ == "__main__":
    for name, value in measure().items():
        print(f"{name:24s} {value:,.6g}")
