"""The closed loop: the paper's Example 2 trends (Tables 3-4), determinism, divergence."""

import numpy as np
import pytest

from etpc.runner import simulate_all, simulate_scenario
from etpc.scenario import load_scenario


@pytest.fixture(scope="module")
def example2():
    return {k: r.summary for k, r in simulate_all(load_scenario("example2")).items()}


def test_table3_trends(example2):
    free, nocomp, prop = example2["delayfree"], example2["nocomp"], example2["proposed"]
    assert all(s["stable"] for s in example2.values())
    assert prop["iae"] < 1.5 * free["iae"]            # close to the delay-free case
    assert nocomp["iae"] > 2 * prop["iae"]            # clearly worse without compensation
    assert nocomp["sc_rate"] > 2 * prop["sc_rate"]    # and it transmits more
    assert abs(prop["sc_rate"] - free["sc_rate"]) < 0.05
    assert prop["delay_bound_violations"] == 0


def test_table4_rates_fall_with_sigma():
    rates = []
    for su, sy in [("0.001", "1e-6"), ("0.01", "1e-5"), ("0.1", "1e-4")]:
        scn = load_scenario("example2", [("controller.kind", "proposed"),
                                         ("trigger.sigma_u", su), ("trigger.sigma_y", sy)])
        s = simulate_scenario(scn, "proposed").summary
        assert s["stable"]
        rates.append((s["sc_rate"], s["ca_rate"]))
    assert rates[0][0] > rates[1][0] > rates[2][0]
    assert rates[0][1] > rates[1][1] > rates[2][1]


def test_step_disturbance_rejected(example2):
    # Event triggering leaves a dead band of about sqrt(σ_y)|y|; the step of -2.5 is gone.
    assert example2["proposed"]["steady_state_error"] < 2e-3


def test_time_triggered_sends_every_sample():
    scn = load_scenario("example1", [("trigger.sigma_u", "0"), ("trigger.sigma_y", "0")])
    s = simulate_scenario(scn, "proposed").summary
    assert s["sc_rate"] == 1.0 and s["ca_rate"] == 1.0


def test_deterministic_given_seed():
    scn = load_scenario("example1-varying")
    a, b = (simulate_scenario(scn, "proposed") for _ in range(2))
    assert np.array_equal(a.log["y_s"], b.log["y_s"]) and a.summary == b.summary
    other = simulate_scenario(load_scenario("example1-varying", [("run.seed", "1")]), "proposed")
    assert not np.array_equal(a.log["d_sc"], other.log["d_sc"])


def test_unknown_disturbance_is_bounded():
    scn = load_scenario("example1")
    res = simulate_scenario(scn, "proposed")
    w_u = res.log["w"][:, 0] - np.where((res.log["t"] >= 9) & (res.log["t"] < 27), -0.2, 0)
    assert np.max(np.abs(w_u)) <= 0.05 and np.std(w_u) > 0.01


def test_divergence_stops_the_run():
    scn = load_scenario("example2", [("controller.kind", "nocomp"),
                                     ("network.sc.delay", "17"), ("network.ca.delay", "17")])
    res = simulate_scenario(scn, "nocomp")
    assert not res.summary["stable"]
    assert "divergence bound" in res.summary["stop_reason"]
    assert res.summary["steps"] < 6000


def test_bound_violations_are_reported():
    scn = load_scenario("example2", [("controller.kind", "proposed"), ("run.duration", "10"),
                                     ("network.sc.delay", "[1, 30]"),
                                     ("network.sc.bounds", "[1, 17]")])
    assert simulate_scenario(scn, "proposed").summary["sc_violations"] > 0


def test_a_runs_packets_agree_with_its_log_and_summary():
    """The packet objects of a compiled run (built from its send logs when first read) are
    the sends of the log, with the summary's losses and disorder."""
    import numpy as np

    from etpc.runner import simulate_scenario
    from etpc.scenario import load_scenario
    scn = load_scenario("example2", [("run.duration", "20"), ("controller.kind", "proposed"),
                                     ("network.sc.loss", '{kind = "bernoulli", p = 0.2}'),
                                     ("network.sc.max_consecutive_losses", "3")])
    res = simulate_scenario(scn, "proposed", keep_log=True)
    for name in ("sc", "ca"):
        link = getattr(res, f"{name}_link")
        stamps = [p.timestamp for p in link.packets]
        assert stamps == np.flatnonzero(res.log[f"{name}_sent"]).tolist()
        assert link.transmissions == res.summary[f"{name}_transmissions"]
        assert link.lost == res.summary[f"{name}_lost"]
        assert link.disorder == res.summary[f"{name}_disorder"]
    assert res.summary["sc_lost"] > 0 and res.summary["ca_disorder"] > 0
