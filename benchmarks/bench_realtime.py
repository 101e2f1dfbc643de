"""Real-time runs on this machine: deadline misses, sample jitter and replay (issue: realtime).

Runs ``etpc testbed experiment1 --realtime --speed F --set controller.kind=proposed --set
run.duration=20 --json`` for F = 4, 2, 1 (the command of the issue's "done when") and prints the
``realtime`` block's figures. Outputs go to ``out/bench/realtime-F/`` (untracked). Timings on a
shared machine are noisy: quote them with the load average printed beside them.
Run: ``python benchmarks/bench_realtime.py`` (about 45 s of wall time).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

SPEEDS = (4.0, 2.0, 1.0)


def run(speed, duration=20.0, out=Path("out/bench")):
    """The ``realtime`` block of one run at ``speed``."""
    folder = out / f"realtime-{speed:g}"
    res = subprocess.run([sys.executable, "-m", "etpc", "testbed", "experiment1", "--realtime",
                          "--speed", str(speed), "--set", "controller.kind=proposed", "--set",
                          f"run.duration={duration}", "--json", "--quiet", "--out", str(folder)],
                         capture_output=True, text=True, timeout=120 + 2 * duration / speed,
                         env=dict(os.environ, MUJOCO_GL="egl"), check=True)
    return json.loads(res.stdout)["realtime"]


def measure():
    """Return the figures as a dict (name -> number)."""
    out = {"load_average_1min": os.getloadavg()[0]}
    for speed in SPEEDS:
        block = run(speed)
        tag = f"{speed:g}x"
        out[f"{tag}_deadline_misses"] = block["deadline_misses"]
        out[f"{tag}_samples"] = block["samples"]
        out[f"{tag}_jitter_p99_us"] = block["jitter_us"]["p99"]
        out[f"{tag}_jitter_max_us"] = block["jitter_us"]["max"]
        out[f"{tag}_plant_work_p99_us"] = block["plant_work_us"]["p99"]
        out[f"{tag}_controller_compute_p99_us"] = block["controller_compute_us"]["p99"]
        out[f"{tag}_replay_max_abs_diff"] = block["replay_max_abs_diff"]
    return out


if __name__ == "__main__":
    for name, value in measure().items():
        print(f"{name:34s} {value:12.4g}")
