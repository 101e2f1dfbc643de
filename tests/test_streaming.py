"""A run that keeps only its summary streams its inputs: the links' draws and the signals are
held one block at a time, and the result is the logged run's, bit for bit."""

import json
import subprocess
import sys

import numpy as np
import pytest

from etpc.network import BLOCK
from etpc.runner import plant_from, signals_from, simulate_scenario, unknown_disturbance
from etpc.scenario import load_scenario

LOSSY = [("network.sc.loss", '{kind = "bernoulli", p = 0.1}'),
         ("network.sc.max_consecutive_losses", "3"),
         ("network.ca.delay", '{kind = "trace", values = [1, 3, 2, 5, 4, 1, 2]}'),
         ("disturbance.unknown_amplitude", "0.2"), ("disturbance.unknown_hold", "7")]


@pytest.mark.parametrize("over", [[], LOSSY])
def test_streamed_run_equals_the_logged_run(over):
    # Longer than one block, so the streamed run moves on to the next draws mid-run.
    duration = (BLOCK + 4321) * 0.01
    scn = load_scenario("example2", [("run.duration", str(duration)),
                                     ("controller.kind", "proposed"), *over])
    streamed = simulate_scenario(scn, "proposed", keep_log=False)
    logged = simulate_scenario(scn, "proposed", keep_log=True)
    assert streamed.summary["steps"] == BLOCK + 4321
    assert streamed.summary == logged.summary
    if over:
        assert streamed.summary["sc_lost"] > 0


def test_signal_windows_are_rows_of_the_whole():
    scn = load_scenario("example2", [("run.duration", "30"), *LOSSY])
    plant = plant_from(scn)
    whole = signals_from(scn, plant)
    full = (whole.r, whole.omega, whole.omega_u)
    cut = [signals_from(scn, plant).window(k, min(k + 333, 3000)) for k in range(0, 3000, 333)]
    for i in range(3):
        assert np.array_equal(np.concatenate([c[i] for c in cut]), full[i])
    # the held values are the seed's uniform draws in order, one row per hold
    rng = np.random.default_rng(np.random.SeedSequence(scn["run"]["seed"]).spawn(3)[2])
    rows = rng.uniform(-1, 1, size=(3000 // 7 + 1, plant.q)) * 0.2
    assert np.array_equal(unknown_disturbance(scn, plant), rows[np.arange(3000) // 7])


PEAK = """
import resource, sys
from etpc.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024, file=sys.stderr)
"""


def _peak(duration, tmp_path):
    out = subprocess.run([sys.executable, "-c", PEAK, "simulate", "example2", "--json",
                          "--set", f"run.duration={duration}",
                          "--set", "controller.kind=proposed"],
                         capture_output=True, text=True, cwd=tmp_path, check=True)
    assert json.loads(out.stdout)["steps"] == round(duration / 0.01)
    return int(out.stderr.strip().splitlines()[-1])


@pytest.mark.slow
def test_memory_is_flat_in_the_duration(tmp_path):
    short, long = _peak(1000, tmp_path), _peak(30000, tmp_path)
    # Held whole, 3 M samples' draws and signals would take about 200 MB more.
    assert long - short < 30e6, f"{(long - short) / 1e6:.0f} MB more for a 30x longer run"
