"""Batches of seeds against single runs: the same compiled code, so equal bit for bit."""

import numpy as np
import pytest

from etpc.batch import simulate_batch, with_seed
from etpc.network import ReceiverBuffer
from etpc.runner import links_from, simulate_scenario
from etpc.scenario import load_scenario

LOSSY = [("network.sc.loss", "{kind = 'bernoulli', p = 0.3}"),
         ("network.sc.max_consecutive_losses", "2"),
         ("network.ca.loss", "{kind = 'gilbert_elliott', p_good_bad = 0.1, p_bad_good = 0.5}"),
         ("network.ca.max_consecutive_losses", "3"),
         ("network.sc.bounds", "[2, 3]")]          # narrower than (5): violations happen


def _two_outputs():
    """Example 1 measuring both states (the sensor trigger has a 2x2 weight), ESO gain by pole
    placement, SC delays 0..2."""
    from scipy.signal import place_poles
    p = load_scenario("example1")["plant"]
    A = np.array(p["A"])
    A_aug = np.block([[A, np.array(p["B"])], [np.zeros((1, 2)), np.eye(1)]])
    C_aug = np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    L = place_poles(A_aug.T, C_aug.T, [0.5, 0.6, 0.7]).gain_matrix.T
    return [("plant.C", "[[1.0, 1.0], [0.0, 1.0]]"), ("controller.L", str(L.tolist())),
            ("trigger.omega_y", "[[1.0, 0.2], [0.2, 2.0]]"), ("trigger.sigma_y", "1e-3"),
            ("network.sc.delay", "[0, 2]")]


TWO_OUTPUTS = _two_outputs()
# Two inputs (u-windows of width 2, a 2x2 trigger weight), varying CA delays; K and L placed
# at {0.9, 0.92} and {0.8, 0.82, 0.85}.
TWO_INPUTS = [("plant.B", "[[0.1035, 0.0], [0.0995, 0.08]]"), ("plant.F", "[[0.1035], [0.0995]]"),
              ("controller.K", "[[-1.0638, -0.5797], [1.3231, -0.154]]"),
              ("controller.L", "[[2.9085], [-2.3784], [0.9]]"),
              ("trigger.omega_u", "[[1.0, 0.3], [0.3, 1.5]]"),
              ("network.ca.delay", "[1, 2]"), ("network.sc.delay", "[0, 2]")]

CASES = [
    ("example1", "proposed", [0, 1, 3], []),
    ("example1-varying", "proposed", [0, 1, 3, 5], []),
    ("example1-varying", "nocomp", [0, 2], []),
    ("example1-varying", "proposed", [0, 1, 4], LOSSY),
    ("example1", "proposed", [0, 1], [("trigger.sigma_u", "0"), ("trigger.sigma_y", "0")]),
    ("example1", "proposed", [0, 1], [("plant.x0", "[300, 0]"), ("run.divergence_bound", "400")]),
    ("example1", "proposed", [0, 1], TWO_OUTPUTS),
    ("example1", "proposed", [0, 1, 2], TWO_INPUTS),
    ("example2", "proposed", [0, 1, 2, 7], [("run.duration", "5")]),
    ("example2", "nocomp", [0, 1, 2, 7], [("run.duration", "5")]),
    ("example2", "delayfree", [0, 3], [("run.duration", "5")]),
]


@pytest.mark.parametrize("name, kind, seeds, overrides", CASES,
                         ids=[f"{c[0]}-{c[1]}-{i}" for i, c in enumerate(CASES)])
def test_batch_equals_scalar_per_seed(name, kind, seeds, overrides):
    scn = load_scenario(name, overrides)
    batched = simulate_batch(scn, kind, seeds, full_log=True)
    for seed, b in zip(seeds, batched):
        s = simulate_scenario(with_seed(scn, seed), kind)
        assert s.summary == b.summary
        assert s.stop_reason == b.stop_reason
        assert s.log.keys() == b.log.keys()
        for key, val in s.log.items():
            np.testing.assert_array_equal(b.log[key], val, err_msg=key)


def test_kernel_links_match_the_link_objects():
    """The compiled links (slots of packets in flight, newest-wins buffer, rule (5)) against
    Link.send / ReceiverBuffer.receive / Link.bound_violated replayed on the run's sends."""
    scn = load_scenario("example1-varying", LOSSY)
    for seed in (0, 1, 4):
        run = simulate_scenario(with_seed(scn, seed), "proposed")
        link = links_from(with_seed(scn, seed))[0]  # fresh: the same draws as the run's
        buf = ReceiverBuffer()
        d, bad = [], []
        for k in range(run.summary["steps"]):
            if run.log["sc_sent"][k]:
                link.send(k, k)
            buf.receive(link.deliver(k), k)
            d.append(-1 if buf.timestamp is None else k - buf.timestamp)
            bad.append(link.bound_violated(k, buf.timestamp))
        np.testing.assert_array_equal(run.log["d_sc"], d)
        np.testing.assert_array_equal(run.log["violation_sc"], bad)
        assert run.summary["sc_disorder"] == link.disorder
        assert run.summary["sc_lost"] == link.lost


def test_cases_exercise_the_events():
    """The cases above include losses, disorder, bound violations and a stopped run."""
    lossy = simulate_batch(load_scenario("example1-varying", LOSSY), "proposed", [0, 1, 4])
    assert sum(r.summary["sc_lost"] + r.summary["ca_lost"] for r in lossy) > 0
    assert sum(r.summary["sc_violations"] for r in lossy) > 0
    assert sum(r.summary["sc_disorder"] for r in lossy) > 0
    stopped = simulate_batch(load_scenario("example1", CASES[5][3]), "proposed", [0])
    assert not stopped[0].summary["stable"] and stopped[0].summary["steps"] < 400
    two_inputs = simulate_batch(load_scenario("example1", TWO_INPUTS), "proposed", [0],
                                full_log=True)[0]
    assert two_inputs.summary["stable"] and two_inputs.log["u"].shape[1] == 2


def test_seed_does_not_depend_on_its_batch():
    scn = load_scenario("example2", [("run.duration", "10")])
    alone = simulate_batch(scn, "proposed", [5], full_log=True)[0]
    among = simulate_batch(scn, "proposed", [9, 5, 3, 11, 12], full_log=True)[1]
    assert alone.summary == among.summary
    for key in ("y_s", "u", "z_hat", "x"):
        np.testing.assert_array_equal(alone.log[key], among.log[key])


def test_acknowledged_batches_too():
    scn = load_scenario("example1-varying", [("controller.applied_inputs", "acknowledged"),
                                             ("run.duration", "5")])
    runs = simulate_batch(scn, "proposed", [0, 1])
    for seed, run in zip([0, 1], runs):
        assert run.summary == simulate_scenario(with_seed(scn, seed), "proposed").summary
