"""Cost of recording and plotting a run: MCAP recorder overhead per sample, plot time.

Run ``PYTHONPATH=. python benchmarks/bench_recording.py``; ``measure()`` returns the figures
(name -> number) for the benchmark aggregator.
"""

import tempfile
import time
from pathlib import Path


def _best(fn, repeat=3):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def measure():
    from etpc.io.figures import plot_traces, trace_from_result
    from etpc.io.recording import McapRecorder
    from etpc.runner import simulate_scenario
    from etpc.scenario import load_scenario
    scn = load_scenario("example2", [("controller.kind", "proposed")])
    steps = int(round(scn["run"]["duration"] / scn["plant"]["Ts"]))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        plain = _best(lambda: simulate_scenario(scn, "proposed"))
        recorded = _best(lambda: simulate_scenario(
            scn, "proposed", [McapRecorder(path, scn, "proposed")]))
        size = path.stat().st_size
        result = simulate_scenario(scn, "proposed")
        trace = trace_from_result("proposed", result)
        plot = _best(lambda: plot_traces([trace], Path(tmp) / "bench.png"), repeat=2)
    return {"loop_us_per_sample": 1e6 * plain / steps,
            "recording_overhead_us_per_sample": 1e6 * (recorded - plain) / steps,
            "mcap_bytes_per_sample": size / steps,
            "plot_s": plot}


if __name__ == "__main__":
    for name, value in measure().items():
        print(f"{name:36s} {value:10.2f}")
