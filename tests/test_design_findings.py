"""Findings about the paper's examples, each pinned by a test (docs/design.md, "Findings").

* The measured SC delay sawtooth 1, 2, 3, 1, … (from the packet delay trace [1, 5, 5] with bounds
  [1, 3]) makes (34) diverge, while (35) decays: M_S's cyclic product and the simulator agree.
* Theorem 1 is infeasible (a solver certificate, with both solvers) for (34), (35) with
  1 <= d^SC <= 3 and for Example 2's bounds; for (34) the divergent sawtooth proves independently
  that no common Lyapunov function can exist.
* The CA transmission rate of (35) in Tables 1-2 depends mostly on the unknown disturbance ω_u,
  which the paper leaves unspecified ("random, max amplitude 0.05").
"""

import numpy as np
import pytest

from etpc.design.interconnection import interconnected_model
from etpc.design.theorem1 import theorem1
from etpc.runner import gains_from, links_from, plant_from, simulate_scenario
from etpc.scenario import load_scenario

SAWTOOTH = [("disturbance.steps", "[[0.0, 0.0]]"), ("disturbance.unknown_amplitude", "0.0"),
            ("reference.kind", '"constant"'), ("reference.value", "0.0"),
            ("controller.kind", '"proposed"'), ("controller.applied_inputs", '"oracle"'),
            ("trigger.sigma_u", "0.0"), ("trigger.sigma_y", "0.0"),
            ("network.sc.bounds", "[1, 3]"),
            ("network.sc.delay", "{kind='trace', values=[1, 5, 5]}"),
            ("plant.x0", "[0.01, -0.01]")]


def sawtooth_rate(name):
    """Growth per step of ξ⁺ = A_{d_k} ξ for d = 1, 2, 3, 1, …: ρ(A_3 A_2 A_1)^{1/3}."""
    scn = load_scenario(name)
    ms = interconnected_model(plant_from(scn), gains_from(scn), (1, 3), (2, 2), 0.0, 0.0)
    A = ms.blocks["A"]
    return float(np.max(np.abs(np.linalg.eigvals(A[2] @ A[1] @ A[0]))) ** (1 / 3))


def test_sawtooth_rates_of_34_and_35():
    assert sawtooth_rate("example1") == pytest.approx(1.1676, abs=1e-4)
    assert sawtooth_rate("example1-designed") == pytest.approx(0.97367, abs=1e-4)


@pytest.mark.parametrize("name", ["example1", "example1-designed"])
def test_simulated_sawtooth_grows_at_the_predicted_rate(name):
    res = simulate_scenario(load_scenario(name, SAWTOOTH + [("run.duration", "12.0")]),
                            "proposed")
    d = res.log["d_sc"]
    assert list(d[1:10]) == [1, 2, 3] * 3
    size = np.linalg.norm(np.hstack([res.log["x"], res.log["z_hat"]]), axis=1)
    k0, k1 = 60, len(size) - 1
    rate = (size[k1] / size[k0]) ** (1 / (k1 - k0))
    # Transients die out slowly for (35) (second eigenvalue close to the first): 1 % here.
    assert rate == pytest.approx(sawtooth_rate(name), rel=1e-2)
    assert (rate > 1.1) if name == "example1" else (rate < 1.0)


@pytest.mark.parametrize("name,overrides", [
    ("example1", [("network.sc.delay", "[1, 3]")]),
    ("example1-designed", [("network.sc.delay", "[1, 3]")]),
    ("example2", []),
])
@pytest.mark.parametrize("sigma", [None, (0.0, 0.0)])
def test_theorem1_is_infeasible_with_a_certificate(name, overrides, sigma):
    scn = load_scenario(name, overrides)
    sc, ca = links_from(scn)
    su, sy = (scn["trigger"]["sigma_u"], scn["trigger"]["sigma_y"]) if sigma is None else sigma
    model = interconnected_model(plant_from(scn), gains_from(scn), sc.bounds, ca.bounds, su, sy)
    for solver in ("CLARABEL", "CVXOPT"):
        res = theorem1(model, 0.996, solver)
        assert res.verdict == "infeasible", (solver, res.status)


def ca_rates(name, hold, seeds):
    out = []
    for seed in seeds:
        scn = load_scenario(name, [("disturbance.unknown_hold", str(hold)),
                                   ("run.seed", str(seed))])
        s = simulate_scenario(scn, "proposed").summary
        out.append((100 * s["sc_rate"], 100 * s["ca_rate"]))
    return np.mean(out, axis=0)


def test_ca_rate_of_35_is_set_by_the_unknown_disturbance_model():
    """Paper, Table 1 (d = 2): (34) SC/CA 98.66/99.34, (35) 92.00/64.44. ω_u drawn afresh every
    sample (our default) gives (35) CA ≈ 84; held 4 samples, ≈ 65, with (34) unchanged."""
    seeds = range(8)
    sc1, ca1 = ca_rates("example1-designed", 1, seeds)
    sc4, ca4 = ca_rates("example1-designed", 4, seeds)
    assert ca1 > 78 and 55 < ca4 < 72
    assert 88 < sc4 < 97 and 88 < sc1 < 98
    for hold in (1, 4):
        sc, ca = ca_rates("example1", hold, seeds)
        assert sc > 96 and ca > 94
