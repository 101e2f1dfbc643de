"""Roll-tracking regression of the test-bed experiments, and the wiring test.

Golden values: tests/golden_testbed.json, made by ``python -m etpc.testbed.regression`` (see
testbed/regression.py for when to regenerate them).
"""

import json
from pathlib import Path

import numpy as np
import pytest

from etpc.runner import build_run, simulate_scenario
from etpc.scenario import load_scenario
from etpc.simulate import LinearPlant
from etpc.testbed.experiments import run_experiment
from etpc.testbed.metrics import tracking_metrics
from etpc.testbed.regression import TOLERANCES, compare

GOLDEN = json.loads((Path(__file__).parent / "golden_testbed.json").read_text())


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in ("experiment1", "experiment2"):
        scn = load_scenario(name)
        out[name] = {label: res for label, res in run_experiment(scn).items()}
    return out


def _metrics(results):
    return {label: tracking_metrics(res, 0.01) for label, res in results.items()}


@pytest.mark.parametrize("name", ["experiment1", "experiment2"])
def test_golden_tracking(runs, name):
    assert GOLDEN["tolerances"] == TOLERANCES
    assert compare(_metrics(runs[name]), GOLDEN["runs"][name]) == []


def test_compare_catches_degraded_tracking(runs):
    golden = GOLDEN["runs"]["experiment1"]
    worse = json.loads(json.dumps(_metrics(runs["experiment1"])))
    worse["proposed"]["steps"][1]["overshoot"] += 5.0
    worse["proposed"]["disturbance"][0]["steady_state_error"] += 2e-3
    msgs = compare(worse, golden)
    assert len(msgs) == 2 and all(m.startswith("proposed:") for m in msgs)


def test_experiment1_as_in_fig9(runs):
    m = _metrics(runs["experiment1"])
    free, nocomp, prop = m["delayfree"], m["nocomp"], m["proposed"]
    assert all(x["stable"] for x in m.values())
    # the proposed scheme tracks every ±5° change like the delay-free loop ...
    for step in prop["steps"]:
        assert step["overshoot"] < 5 and step["settling_time"] is not None
        assert step["settling_time"] < 3.0
    # ... and rejects the -2.5 V load to within two encoder counts
    assert prop["disturbance"][0]["steady_state_error"] < 2 * 2 * np.pi / 8192
    assert prop["iae"] < 1.25 * free["iae"]
    # without compensation it is clearly worse and transmits more
    assert max(s["overshoot"] for s in nocomp["steps"]) > 4 * max(s["overshoot"]
                                                                  for s in prop["steps"])
    assert nocomp["iae"] > 1.3 * prop["iae"]
    assert nocomp["sc_rate"] > 2 * prop["sc_rate"]


def test_experiment2_rates_fall_with_sigma(runs):
    s = [r.summary for r in runs["experiment2"].values()]
    assert list(runs["experiment2"]) == ["su=0.001,sy=1e-6", "su=0.01,sy=1e-5", "su=0.1,sy=1e-4"]
    assert all(x["stable"] for x in s)
    assert s[0]["ca_rate"] > s[1]["ca_rate"] > s[2]["ca_rate"]
    # SC barely moves in Table 5 (10.33 %, 10.16 %, 10.02 %); here the first two are within
    # half a point of each other, in either order depending on the delay draw
    assert s[2]["sc_rate"] < min(s[0]["sc_rate"], s[1]["sc_rate"])
    assert abs(s[0]["sc_rate"] - s[1]["sc_rate"]) < 0.01


@pytest.mark.parametrize("name", ["experiment1", "experiment2"])
def test_wiring_linear_plant_reproduces_simulate(name):
    """The test-bed's loop with (36) in place of MuJoCo is `etpc simulate`, sample for sample."""
    scn = load_scenario(name, [("run.duration", "40")])

    def linear(vscn):
        parts = build_run(vscn, vscn["controller"]["kind"][0])
        return LinearPlant(parts.plant, parts.x0)

    ours = run_experiment(scn, plant_factory=linear)
    from etpc.testbed.experiments import run_labels
    for label, vscn, kind in run_labels(scn):
        ref = simulate_scenario(vscn, kind)
        assert ours[label].summary == ref.summary
        for key, val in ref.log.items():
            assert np.array_equal(ours[label].log[key], val), (label, key)


def test_a_variant_is_the_scenario_with_its_overrides():
    from etpc.testbed.experiments import variants
    label, scn = variants(load_scenario("experiment2"))[2]
    assert label == "su=0.1,sy=1e-4"
    assert scn == load_scenario("experiment2", [("trigger.sigma_u", "0.1"),
                                                ("trigger.sigma_y", "1e-4"),
                                                ("testbed.variants", "[]")])
