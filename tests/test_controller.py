"""The controller (8)-(17): against the literal transcription, Corollary 1, K_w, set-points."""

import numpy as np
import pytest

from etpc.controller import ETPController
from etpc.model import Gains, Plant
from etpc.reference import ReferenceController
from etpc.runner import build_run, gains_from, plant_from
from etpc.scenario import load_scenario
from etpc.simulate import LinearPlant, closed_loop


def _run(parts, controller=None):
    return closed_loop(LinearPlant(parts.plant, parts.x0), controller or parts.controller,
                       parts.sensor_trigger, parts.sc_link, parts.ca_link, parts.signals,
                       parts.divergence_bound, kind=parts.kind)


def _replay(ctrl, log):
    """Step ``ctrl`` through the inputs a run's controller saw: the buffer's timestamp and
    payload (the sensor value measured at T), the set-point and the applied input."""
    z, sent = [], []
    for k in range(len(log["k"])):
        d = int(log["d_sc"][k])
        T = None if d < 0 else k - d
        z.append(ctrl.z_hat.copy())
        sent.append(ctrl.step(k, T, None if T is None else log["y"][T], log["r"][k])[2])
        ctrl.record_applied(k, log["u_applied"][k])
    return np.array(z), np.array(sent)


def _one_step(ref, log):
    """At every k, put the reference in the run's state (ẑ_k, past u and ū, last sent u) and
    step it once: the worst |ẑ_{k+1} − run's| and its trigger decisions. One step at a time,
    because the controller alone (without the plant) amplifies rounding differences."""
    worst, sent = 0.0, []
    steps = len(log["k"])
    for k in range(steps - 1):
        d = int(log["d_sc"][k])
        T = None if d < 0 else k - d
        ref.z_hat = log["z_hat"][k].copy()
        if k:
            ref.u[k - 1] = log["u"][k - 1]
        ref.u_sent = log["u"][k - 1].copy() if k else None
        sent.append(ref.step(k, T, None if T is None else log["y"][T], log["r"][k])[2])
        ref.record_applied(k, log["u_applied"][k])
        worst = max(worst, float(np.max(np.abs(ref.z_hat - log["z_hat"][k + 1]))))
    return worst, np.array(sent)


@pytest.mark.parametrize("name, overrides", [
    ("example1", []),
    ("example1-varying", []),
    ("example2", [("run.duration", "8")]),
    ("example2", [("run.duration", "5"), ("network.sc.loss", "{kind='bernoulli', p=0.3}"),
                  ("network.sc.max_consecutive_losses", "2"), ("network.ca.delay", "[1, 5]")]),
])
def test_precomputed_schedule_equals_literal_transcription(name, overrides):
    scn = load_scenario(name, overrides)
    for kind in scn["controller"]["kind"]:
        fast = _run(build_run(scn, kind))
        parts = build_run(scn, kind)
        c = parts.controller
        ref = ReferenceController(parts.plant, gains_from(scn), c.sc_bounds, c.ca_bounds,
                                  scn["trigger"]["sigma_u"], scn["trigger"]["omega_u"], kind)
        worst, sent_ref = _one_step(ref, fast.log)
        z_api, sent_api = _replay(build_run(scn, kind).controller, fast.log)
        assert worst < 1e-9
        assert np.array_equal(fast.log["ca_sent"][:-1], sent_ref)
        # ETPController.step is the loop's own code: the same run, bit for bit
        assert np.array_equal(fast.log["z_hat"], z_api)
        assert np.array_equal(fast.log["ca_sent"], sent_api)


@pytest.mark.parametrize("name", ["example1-varying", "example2"])
def test_corollary1_eigenvalues(name):
    """Ā_k has eig(A + BK) ∪ eig(𝒜 − ℒ𝒞) ∪ m zeros for every SC delay d."""
    scn = load_scenario(name)
    plant = plant_from(scn)
    c = build_run(scn, "proposed").controller
    Bt, Kz, Kaug = c.art.B_tilde, c.K_z, c.K_aug
    n, m, nz = plant.n, plant.m, plant.n + plant.r
    expected = np.concatenate([np.linalg.eigvals(plant.A + plant.B @ c.K),
                               np.linalg.eigvals(plant.A_aug - c.L @ plant.C_aug), np.zeros(m)])
    for d in range(c.sc_bounds[0], c.sc_bounds[1] + 1):
        A_bar = np.block([[plant.A + Bt @ Kz, np.zeros((n, m)), -Bt @ Kaug],
                          [Kz, np.zeros((m, m)), -Kaug],
                          [np.zeros((nz, n + m)), c.schedule.Z[d]]])
        got = np.sort_complex(np.linalg.eigvals(A_bar))
        assert np.allclose(got, np.sort_complex(expected), atol=1e-6), d


@pytest.mark.parametrize("name, expected", [("example1", -1.1511), ("example1-designed", -1.1529)])
def test_k_w_auto_matches_paper(name, expected):
    c = build_run(load_scenario(name), "proposed").controller
    assert round(float(c.k_w[0, 0]), 4) == expected


def test_k_w_example2_differs_from_paper_and_rejects_the_step():
    scn = load_scenario("example2", [("controller.kind", "proposed"),
                                     ("trigger.sigma_u", "0"), ("trigger.sigma_y", "0")])
    ours = _run(build_run(scn, "proposed"))
    assert round(float(ours.controller.k_w[0, 0]), 3) == -1.407
    assert ours.summary["steady_state_error"] < 1e-6
    scn["controller"]["k_w"] = [[-1.954]]
    paper = _run(build_run(scn, "proposed"))
    assert paper.summary["steady_state_error"] > 100 * ours.summary["steady_state_error"]


def test_oracle_and_acknowledged_agree_at_constant_ca_delay():
    scn = load_scenario("example2", [("controller.kind", "proposed"), ("run.duration", "20"),
                                     ("network.ca.delay", "6")])
    runs = {}
    for mode in ("oracle", "acknowledged"):
        scn["controller"]["applied_inputs"] = mode
        runs[mode] = _run(build_run(scn, "proposed"))
    assert np.allclose(runs["oracle"].log["u"], runs["acknowledged"].log["u"], atol=1e-12)
    scn["network"]["ca"]["delay"] = {"kind": "uniform", "low": 1, "high": 17, "hold": 50}
    scn["controller"]["applied_inputs"] = "acknowledged"
    varying = _run(build_run(scn, "proposed"))
    assert not np.allclose(runs["oracle"].log["u"], varying.log["u"])  # the test can fail


def test_step_arguments_are_checked():
    p = Plant(A=[[1, 0.01], [0, 1]], B=[0, 0.001], F=[0, 0.001], C=[[1, 0]], Cs=[[1, 0]],
              Ts=0.01)
    c = ETPController(p, Gains([[-50, -45]], [0.57, 3.62, 60]), (1, 5), (1, 5), 0.01, 1.0)
    scalar = c.step(0, 0, 0.1, 0.2)
    c.reset()
    vector = c.step(0, 0, np.array([0.1]), np.array([0.2]))
    assert all(np.array_equal(a, b) for a, b in zip(scalar, vector))
    with pytest.raises(ValueError, match="timestamp: 3 is later than k = 2"):
        c.step(2, 3, 0.1, 0.2)
    with pytest.raises(ValueError, match=r"y_tilde: expected shape \(1,\)"):
        c.step(2, 1, [0.1, 0.2], 0.2)
    with pytest.raises(ValueError, match="r: expected shape"):
        c.step(2, 1, 0.1, [[0.2, 0.1]])


def test_bad_kind_and_mode():
    p = Plant(A=[[1, 0.01], [0, 1]], B=[0, 0.001], F=[0, 0.001], C=[[1, 0]], Cs=[[1, 0]],
              Ts=0.01)
    g = Gains([[-50, -45]], [0.57, 3.62, 60])
    with pytest.raises(ValueError, match="controller.kind: expected one of"):
        ETPController(p, g, (1, 2), (1, 2), 0.0, 1.0, kind="smith")
    with pytest.raises(ValueError, match="controller.applied_inputs"):
        ETPController(p, g, (1, 2), (1, 2), 0.0, 1.0, applied_inputs="guess")
