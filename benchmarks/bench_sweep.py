"""``etpc sweep`` throughput with 1 and 2 local Dask workers (issue: scale).

Runs per second of a sweep of Example 2 (``proposed`` only, 60 s runs, 2 σ_u values, tasks of
100 seeds) with the default exact engine (``etpc simulate``'s loop, 40 seeds) and with
``--batched`` (200 seeds): in this process, then on a LocalCluster of 1 and of 2 worker
processes. Cluster start-up is timed apart (``cluster_start_s``), not counted in runs/s.
Run: ``python benchmarks/bench_sweep.py``.
"""

from __future__ import annotations

import tempfile
import time

from etpc.sweep import SweepPlan, parse_grid, run_sweep
from etpc.sweep_cli import open_client


def _plan(seeds, duration, engine):
    return SweepPlan("example2", (("controller.kind", "proposed"),
                                  ("run.duration", str(duration))),
                     tuple(parse_grid(["trigger.sigma_u=0.01,0.1"])), tuple(range(seeds)),
                     engine=engine, batch_size=100)


def _runs_per_s(plan, client):
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        run_sweep(plan, out, client)
        return len(plan.points()) * len(plan.seeds) / (time.perf_counter() - start)


def measure(seeds=200, duration=60.0):
    """Return the figures as a dict (name -> number)."""
    plans = {"scalar": _plan(seeds // 5, duration, "scalar"),
             "batched": _plan(seeds, duration, "batch")}
    figures = {f"{name}_serial_runs_per_s": _runs_per_s(plan, None)
               for name, plan in plans.items()}
    for workers in (1, 2):
        start = time.perf_counter()
        client, cluster = open_client(workers)
        figures[f"cluster{workers}_start_s"] = time.perf_counter() - start
        try:
            for name, plan in plans.items():
                figures[f"{name}_workers{workers}_runs_per_s"] = _runs_per_s(plan, client)
        finally:
            client.close()
            cluster.close()
    return figures


if __name__ == "__main__":
    for name, value in measure().items():
        print(f"{name:24s} {value:,.6g}")
