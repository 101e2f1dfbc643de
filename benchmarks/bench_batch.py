"""Scalar and batched closed-loop speed on Example 2. Targets: batched >= 5 M samples/s on one
core at batch 1000 (the scalar figure is bench_controller.py's).

Controller-samples per second of the ``proposed`` controller on Example 2 (60 s = 6,000 samples
per run): the scalar loop (:func:`etpc.runner.simulate_scenario`, one seed after the other) and
the batched loop (:func:`etpc.batch.simulate_batch`, 1,000 seeds at once, best of 3 batches of
other seeds; ``batch_first_*``: the first of them), both end to end:
building the links and disturbances of every seed and summarising every run included.
``*_per_cpu_s`` divide by the process's CPU time instead of wall time: on a shared machine that
is the rate of one core. ``kernel_*``: the compiled loop alone on the same 1,000 seeds (links,
signals and summaries built outside the timing). Run: ``python benchmarks/bench_batch.py``
(one process, one thread).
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


def kernel_only(scn, batch):
    """CPU seconds of the compiled loop alone (``run_linear`` over every seed's samples, as
    :func:`etpc.simulate.run_batch` calls it), the links, signals and summaries built outside
    the timing. Best of 3."""
    import numpy as np

    from etpc import _aot
    from etpc.runner import build_run, links_from
    from etpc.simulate import _scratch, prepare_run
    parts = build_run(scn, "proposed")
    plant, steps = parts.plant, parts.signals.steps
    links = [links_from(with_seed(scn, s)) for s in range(batch)]
    w0 = (parts.signals.omega + parts.signals.omega_u)[None]
    best = float("inf")
    for _ in range(3):
        run = prepare_run(parts.controller, parts.sensor_trigger, [lk[0] for lk in links],
                          [lk[1] for lk in links], steps, plant.n, False)
        x = np.tile(parts.x0, (batch, 1))
        w = np.ascontiguousarray(np.repeat(w0, batch, axis=0))
        r = np.ascontiguousarray(parts.signals.r, dtype=float)
        args = (*run.args(), plant.A, plant.B, plant.F, plant.C, plant.Cs, x, w, r, 1e3, 0,
                steps, _scratch(plant))
        start = time.process_time()
        _aot.run_linear(*args)
        best = min(best, time.process_time() - start)
    return best


def measure(batch=1000, duration=60.0, scalar_seeds=3, repeats=3):
    """Return the figures as a dict (name -> number). The batch is timed ``repeats`` times, on
    seeds 0..batch−1, batch..2·batch−1, ...: the best, and the first (which also pays for the
    process's first touch of that much memory)."""
    scn = load_scenario("example2", [("controller.kind", "proposed"),
                                     ("run.duration", str(duration))])
    steps = int(round(duration / scn["plant"]["Ts"]))

    def scalar():
        for seed in range(scalar_seeds):
            simulate_scenario(with_seed(scn, seed), "proposed", keep_log=False)

    simulate_batch(scn, "proposed", [0])   # load the compiled code before timing
    wall_s, cpu_s = _timed(scalar)
    times = [_timed(lambda i=i: simulate_batch(scn, "proposed", range(i * batch, (i + 1) * batch)))
             for i in range(repeats)]
    (wall_b, cpu_b), first = min(times, key=lambda wc: wc[1]), times[0]
    scalar_samples, batch_samples = scalar_seeds * steps, batch * steps
    cpu_k = kernel_only(scn, batch)
    return {"kernel_samples_per_cpu_s": batch_samples / cpu_k,
            "kernel_ns_per_sample": 1e9 * cpu_k / batch_samples,
            "scalar_samples_per_s": scalar_samples / wall_s,
            "scalar_samples_per_cpu_s": scalar_samples / cpu_s,
            "batch_samples_per_s": batch_samples / wall_b,
            "batch_samples_per_cpu_s": batch_samples / cpu_b,
            "batch_first_samples_per_cpu_s": batch_samples / first[1],
            "batch_size": batch,
            "batch_seconds": wall_b,
            "batch_speedup": (batch_samples / cpu_b) / (scalar_samples / cpu_s)}


if __name__ == "__main__":
    for name, value in measure().items():
        print(f"{name:30s} {value:,.6g}")
