"""The scalar linear loop against the naive transcription, in the same run.

Baseline: :class:`etpc.reference.ReferenceController` (matrix powers formed every sample) in a
plain Python loop over the public classes (LinearPlant, EventTrigger, Link, ReceiverBuffer).
Measured: the compiled loop (:func:`etpc.runner.simulate_scenario`, summary only) on the same
600 s Example 2 run (``proposed``), in process, and ``etpc simulate`` as a whole process
(start-up, imports and the cached compiled code included). Targets: >= 1 M samples/s and
>= 100x the naive transcription. The naive loop runs ``naive_duration`` s (its rate does not
depend on the duration). The first run after an install (compile latency) is bench_startup's.
The child processes keep their bytecode in ``out/bench/pycache`` (an installed package has its
.pyc files; ``PYTHONDONTWRITEBYTECODE`` would make every start compile etpc's sources).
Run: ``python benchmarks/bench_controller.py``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from etpc.network import ReceiverBuffer
from etpc.reference import ReferenceController
from etpc.runner import build_run, gains_from, simulate_scenario
from etpc.scenario import load_scenario
from etpc.simulate import LinearPlant


def naive_loop(scn):
    """The loop of etpc.simulate written plainly around the reference controller."""
    parts = build_run(scn, "proposed")
    c = parts.controller
    ref = ReferenceController(parts.plant, gains_from(scn), c.sc_bounds, c.ca_bounds,
                              scn["trigger"]["sigma_u"], scn["trigger"]["omega_u"])
    plant = LinearPlant(parts.plant, parts.x0)
    sc_buf, ca_buf = ReceiverBuffer(), ReceiverBuffer()
    w = parts.signals.omega + parts.signals.omega_u
    for k in range(parts.signals.steps):
        y, _ = plant.output()
        held, fired = parts.sensor_trigger.update(y)
        if fired:
            parts.sc_link.send(k, held)
        sc_buf.receive(parts.sc_link.deliver(k), k)
        _, u, sent = ref.step(k, sc_buf.timestamp, sc_buf.payload, parts.signals.r[k])
        if sent:
            parts.ca_link.send(k, u)
        ca_buf.receive(parts.ca_link.deliver(k), k)
        applied = ca_buf.payload if ca_buf.timestamp is not None else u * 0
        ref.record_applied(k, applied)
        plant.advance(applied, w[k])


def _timed(func):
    start = time.perf_counter()
    func()
    return time.perf_counter() - start


#: Targets of the figures that have one (issue 10), printed next to them.
TARGETS = {"loop_samples_per_s": ">= 1e6", "process_speedup_over_naive": ">= 100"}
PYCACHE = Path(__file__).resolve().parents[1] / "out" / "bench" / "pycache"


def _child_env():
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "PYTHONPYCACHEPREFIX": str(PYCACHE)}


def measure(duration=600.0, naive_duration=20.0, repeats=3):
    """Return the figures as a dict (name -> number)."""
    over = [("controller.kind", "proposed"), ("run.duration", str(duration))]
    scn = load_scenario("example2", over)
    steps = int(round(duration / scn["plant"]["Ts"]))
    simulate_scenario(load_scenario("example2", [("run.duration", "1")]), "proposed")  # warm
    t_loop = min(_timed(lambda: simulate_scenario(scn, "proposed", keep_log=False))
                 for _ in range(repeats))
    cmd = [sys.executable, "-m", "etpc", "simulate", "example2",
           *(f"--set={k}={v}" for k, v in over), "--json"]
    t_process = min(_timed(lambda: subprocess.run(cmd, check=True, capture_output=True,
                                                  env=_child_env())) for _ in range(repeats))
    naive = load_scenario("example2", [("controller.kind", "proposed"),
                                       ("run.duration", str(naive_duration))])
    t_naive = _timed(lambda: naive_loop(naive)) * duration / naive_duration
    return {"loop_samples_per_s": steps / t_loop,
            "process_samples_per_s": steps / t_process,
            "naive_samples_per_s": steps / t_naive,
            "loop_speedup_over_naive": t_naive / t_loop,
            "process_speedup_over_naive": t_naive / t_process,
            "etpc_simulate_600s_process_s": t_process}


if __name__ == "__main__":
    for key, value in measure().items():
        target = f"(target {TARGETS[key]})" if key in TARGETS else ""
        print(f"{key:40s} {value:>14,.6g}  {target}")
