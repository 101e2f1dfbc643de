"""Benchmark of the design package: Theorem 1 per solver (Examples 1 and 2) and CCL iterations.

Prints, per solver, the wall time of one Theorem 1 analysis (two solves and the no-margin
re-check, compile excluded: the problem is compiled once, as in the CCL), the γ found and the
status; then the time per CCL iteration on Example 1. ``measure()`` returns the figures as a
dict for the aggregator. Goals (issue 3): <= 1 s for Example 2's 17 LMIs, <= 1 s per CCL
iteration after the first.

Run: ``PYTHONPATH=. python benchmarks/bench_design.py``
"""

from __future__ import annotations

import time

import numpy as np

from etpc.design.ccl import CCLSettings, ccl
from etpc.design.gains import placed_observer
from etpc.design.interconnection import interconnected_model
from etpc.design.lmi import SOLVERS
from etpc.design.theorem1 import Theorem1Problem
from etpc.model import Gains
from etpc.runner import gains_from, links_from, plant_from
from etpc.scenario import load_scenario


def _model(name):
    if name == "example2-slowL":
        # Example 2's bounds (17 LMIs) with a slower ESO, ℒ placing 𝒜 − ℒ𝒞 at 0.97..0.98,
        # σ = 0 and β = 1: the (37) gains give an infeasible Theorem 1, this one a feasible one.
        scn = load_scenario("example2")
        plant = plant_from(scn)
        gains = Gains(gains_from(scn).K, placed_observer(plant, [0.97, 0.975, 0.98]))
        sc, ca = links_from(scn)
        return interconnected_model(plant, gains, sc.bounds, ca.bounds, 0.0, 0.0), 1.0
    scn = load_scenario(name)
    sc, ca = links_from(scn)
    trig = scn["trigger"]
    return interconnected_model(plant_from(scn), gains_from(scn), sc.bounds, ca.bounds,
                                trig["sigma_u"], trig["sigma_y"]), scn["design"]["beta"]


# SCS otherwise runs to its default 100000 iterations (90 s on example2-slowL) and still fails.
OPTIONS = {"SCS": {"max_iters": 5000}}


def measure(repeats=2):
    """name -> number: Theorem 1 seconds and γ per example and solver, CCL s/iteration."""
    out = {}
    for name in ("example1", "example2", "example2-slowL"):
        model, beta = _model(name)
        problem = Theorem1Problem(model.structure, model.channels)
        for solver in ("auto",) + SOLVERS:
            best, res = np.inf, None
            for _ in range(repeats):
                t0 = time.perf_counter()
                res = problem.solve(model, beta, solver, options=OPTIONS.get(solver))
                best = min(best, time.perf_counter() - t0)
            out[f"theorem1_{name}_{solver}_s"] = best
            out[f"theorem1_{name}_{solver}_gamma"] = res.gamma if res.feasible else float("nan")
            out[f"theorem1_{name}_{solver}_feasible"] = float(res.feasible)
        out[f"theorem1_{name}_lmis"] = len(model.structure.delays)
    scn = load_scenario("example1")
    res = ccl(plant_from(scn), gains_from(scn), (2, 2), (2, 2), 3e-4, 3e-5, 0.996,
              CCLSettings(iterations=6))
    secs = res.seconds_per_iteration
    out["ccl_example1_first_iteration_s"] = secs[0] if secs else float("nan")
    out["ccl_example1_mean_iteration_s"] = float(np.mean(secs[1:])) if len(secs) > 1 else \
        float("nan")
    return out


if __name__ == "__main__":
    for key, value in measure().items():
        print(f"{key:45s} {value:.4g}")
