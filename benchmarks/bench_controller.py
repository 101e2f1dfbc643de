"""Controller step cost and end-to-end speed of Example 2 (issue: etpc core).

Prints µs per controller step for the precomputed ``proposed`` controller and for the
straightforward :class:`etpc.reference.ReferenceController`, and the end-to-end time and
samples per second of a 600 s Example 2 run with each.
Run: ``python benchmarks/bench_controller.py``.
"""

from __future__ import annotations

import time

import numpy as np

from etpc.reference import ReferenceController
from etpc.runner import build_run, gains_from
from etpc.scenario import load_scenario
from etpc.simulate import LinearPlant, closed_loop


def _step_cost(controller, steps, rng):
    """Mean µs of ``controller.step`` over a recorded-free synthetic input stream."""
    ys = rng.normal(size=(steps, 1)) * 0.01
    r = np.zeros(1)
    u_bar = np.zeros(1)
    start = time.perf_counter()
    for k in range(steps):
        T = max(k - 1 - (k % 17), 0)
        controller.step(k, T, ys[T], r)
        controller.record_applied(k, u_bar)
    return (time.perf_counter() - start) / steps * 1e6


def _loop_time(scn, make_controller=None):
    parts = build_run(scn, "proposed")
    ctrl = parts.controller
    if make_controller is not None:
        ctrl = make_controller(parts)
    start = time.perf_counter()
    result = closed_loop(LinearPlant(parts.plant, parts.x0), ctrl, parts.sensor_trigger,
                         parts.sc_link, parts.ca_link, parts.signals, parts.divergence_bound,
                         kind="proposed")
    return time.perf_counter() - start, result


def measure(duration=600.0):
    """Return the figures as a dict (name -> number)."""
    scn = load_scenario("example2", [("controller.kind", "proposed"),
                                     ("run.duration", str(duration))])
    rng = np.random.default_rng(0)
    parts = build_run(scn, "proposed")
    fast_us = _step_cost(parts.controller, 20000, rng)

    def naive(parts):
        c = parts.controller
        return ReferenceController(parts.plant, gains_from(scn), c.sc_bounds, c.ca_bounds,
                                   scn["trigger"]["sigma_u"], scn["trigger"]["omega_u"])

    naive_us = _step_cost(naive(build_run(scn, "proposed")), 2000, rng)
    t_fast, res = _loop_time(scn)
    t_naive, _ = _loop_time(scn, naive)
    steps = res.summary["steps"]
    return {
        "controller_step_us_proposed": fast_us,
        "controller_step_us_naive": naive_us,
        "example2_600s_run_s": t_fast,
        "example2_600s_run_naive_s": t_naive,
        "example2_speedup_vs_naive": t_naive / t_fast,
        "example2_samples_per_s": steps / t_fast,
    }


if __name__ == "__main__":
    for key, value in measure().items():
        print(f"{key:40s} {value:.6g}")
