"""CCL (Section 5.1), step (i) helpers and the ``etpc design`` CLI."""

import json

import numpy as np
import pytest

from etpc.artstein import artstein
from etpc.cli import main
from etpc.design import lmi
from etpc.design.ccl import CCLSettings, _CCLStep, ccl
from etpc.design.gains import dlqr_gain, placed_observer, placed_state_feedback, steady_state_maps
from etpc.design.interconnection import DesignError, interconnected_model
from etpc.design.theorem1 import theorem1
from etpc.runner import gains_from, plant_from
from etpc.scenario import load_scenario
from etpc.steady_state import k_w_steady_state


@pytest.fixture(scope="module")
def example1():
    scn = load_scenario("example1")
    return plant_from(scn), gains_from(scn)


@pytest.fixture(scope="module")
def designed(example1):
    plant, gains = example1
    return ccl(plant, gains, (2, 2), (2, 2), 3e-4, 3e-5, 0.996, CCLSettings(iterations=6))


def test_ccl_returns_a_verified_better_design(example1, designed):
    plant, _ = example1
    res = designed
    assert res.verified and res.improved
    assert len(res.history) == 6 and any(h["accepted"] for h in res.history)
    assert res.gamma < res.start.gamma
    assert res.sigma_u >= 3e-4 and res.sigma_y >= 3e-5
    assert res.sigma_u > 3e-4 or res.sigma_y > 3e-5
    # Independent re-check: a fresh Theorem 1 on the returned design agrees.
    model = interconnected_model(plant, type(example1[1])(res.K, res.L, res.Kw), (2, 2),
                                 (2, 2), res.sigma_u, res.sigma_y)
    again = theorem1(model, res.beta)
    assert again.feasible and again.gamma == pytest.approx(res.gamma, rel=1e-4)
    # K_w stays on the steady-state condition (docs/theory.md, section 5), checked on the plant
    # itself.
    art = artstein(plant.A, plant.B, 2, 2)
    assert plant_steady_ys(plant, art, res.K, res.Kw) < 1e-10


def test_ccl_step_is_affine_and_compiled_once(example1, designed):
    plant, gains = example1
    model = interconnected_model(plant, gains, (2, 2), (2, 2), 3e-4, 3e-5)
    step = _CCLStep(model.structure, model.channels, tie_k_w=True)
    compiled = step.lmi.problem
    T = np.eye(model.structure.dims()["xi"])
    ev = lambda x: step.evaluate(x, 1e-3, 1e-4, 0.99, 9.0, T)  # noqa: E731
    F0, F = lmi.affine_coefficients(ev, step.packing.size)
    x = np.random.default_rng(1).normal(size=step.packing.size)
    for f0, f, M in zip(F0, F, ev(x)):
        assert np.allclose((f0 + f @ x).reshape(M.shape, order="F"), M, atol=1e-8)
    assert compiled.is_dpp() and step.lmi.problem is compiled


def plant_steady_ys(plant, art, K, Kw):
    """max |C_s x_∞| per unit ω relative to K_w = 0, from the plant's own equations.

    With u constant the plant is x = A x + B u + F ω (any CA delay) and the predictor (12)
    gives z = x + Γ₁ u, so u = K_z (x + Γ₁ u) + K_w ω: no B̃ and no steady-state code used.
    """
    n, m = plant.n, plant.m
    Kz = art.k_z(K)
    M = np.block([[np.eye(n) - plant.A, -plant.B], [-Kz, np.eye(m) - Kz @ art.Gamma1]])

    def ys(kw):
        sol = np.linalg.solve(M, np.vstack([plant.F, kw]))
        return plant.Cs @ sol[:n]
    return float(np.abs(ys(Kw)).max() / np.abs(ys(np.zeros_like(Kw))).max())


def test_steady_state_maps_reject_on_the_plant(example1):
    plant, gains = example1
    for h in ((2, 2), (1, 4)):
        art = artstein(plant.A, plant.B, *h)
        Z, U = steady_state_maps(plant, art)
        for K in (gains.K, dlqr_gain(plant)):
            assert plant_steady_ys(plant, art, K, U - art.k_z(K) @ Z) < 1e-10
            assert plant_steady_ys(plant, art, K, k_w_steady_state(plant, art.k_z(K), art)) \
                < 1e-10


def test_step_i_helpers(example1):
    plant, _ = example1
    K = placed_state_feedback(plant, [0.8, 0.85])
    assert np.allclose(np.sort(np.linalg.eigvals(plant.A + plant.B @ K).real), [0.8, 0.85])
    L = placed_observer(plant, [0.3, 0.4, 0.5])
    assert np.allclose(np.sort(np.linalg.eigvals(plant.A_aug - L @ plant.C_aug).real),
                       [0.3, 0.4, 0.5])
    with pytest.raises(DesignError, match="observer poles"):
        placed_observer(plant, [0.3, 0.4, 1.5])


def test_cli_analyze_json(capsys):
    code = main(["design", "analyze", "example1", "--set", "trigger.sigma_u=3e-4",
                 "--set", "trigger.sigma_y=3e-5", "--set", "design.beta=0.996", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    for key in ("feasible", "gamma", "beta", "sigma_u", "sigma_y", "omega_u", "omega_y",
                "status", "solve_s"):
        assert key in out
    assert out["feasible"] and out["verdict"] == "feasible"
    assert out["gamma"] == pytest.approx(4.057409, rel=1e-4)   # PINNED_GAMMA, theorem1 tests
    # The honest names: the real loop's exact norm (0.2102) and M_S with w̄ = 0 (0.2244).
    assert out["hinf_closed_loop"] == pytest.approx(0.2102, abs=1e-3)
    assert out["hinf_delta_zero"] == pytest.approx(0.2244, abs=1e-3)
    assert out["gamma"] >= max(out["hinf_closed_loop"], out["hinf_delta_zero"])
    assert out["k_w_condition"] < 1e3 and out["warnings"] == []
    assert max(out["certificate"]["theta_max_eig"]) < 0


@pytest.mark.parametrize("args,msg", [
    (["--set", "design.beta=1.5"], "design.beta"),
    (["--set", "controller.K=[[0.5, 0.5]]"], "not Schur"),
    (["--set", "network.sc.bounds=[3, 1]"], "network.sc.bounds"),
    (["--set", "trigger.sigma_y=-1"], "trigger.sigma_y"),
])
def test_cli_bad_input_is_one_line_exit_2(capsys, args, msg):
    assert main(["design", "analyze", "example1", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and len(err.splitlines()) == 1


def test_cli_ccl_out_simulates_with_fewer_transmissions(tmp_path, capsys):
    out = tmp_path / "designed.toml"
    code = main(["design", "ccl", "example1", "--maximize", "sigma_u,sigma_y",
                 "--iterations", "6", "--json", "--out", str(out)])
    res = json.loads(capsys.readouterr().out)
    assert code == 0 and res["verified"] and out.exists()
    for key in ("K", "L", "k_w", "verified", "iterations", "gamma", "sigma_u", "sigma_y"):
        assert key in res
    assert main(["simulate", str(out), "--json"]) == 0
    new = json.loads(capsys.readouterr().out)
    assert main(["simulate", "example1", "--json"]) == 0
    old = json.loads(capsys.readouterr().out)
    assert new["stable"]
    assert new["sc_transmissions"] + new["ca_transmissions"] < \
        old["sc_transmissions"] + old["ca_transmissions"]
    assert main(["design", "ccl", "example1", "--maximize", "gamma"]) == 2


def test_ccl_gamma_respects_the_hinf_lower_bound(example1, designed):
    from etpc.design.hinf import hinf_norm
    plant, gains = example1
    model = interconnected_model(plant, type(gains)(designed.K, designed.L, designed.Kw),
                                 (2, 2), (2, 2), 0.0, 0.0)
    b = model.blocks
    assert designed.gamma >= hinf_norm(b["A"][0], b["F"], b["Cs"])


def test_ccl_interrupted_keeps_the_best_verified_design(example1):
    plant, gains = example1
    seen = []

    def stop_after_first(entry):
        seen.append(entry)
        raise KeyboardInterrupt
    res = ccl(plant, gains, (2, 2), (2, 2), 3e-4, 3e-5, 0.996, CCLSettings(iterations=5),
              progress=stop_after_first)
    assert res.interrupted and res.verified and len(res.history) == 1
    assert res.gamma == (res.analysis.gamma if res.improved else res.start.gamma)


def test_cli_ccl_unverified_start_writes_nothing(tmp_path, capsys):
    out = tmp_path / "x.toml"
    assert main(["design", "ccl", "example2", "--iterations", "1", "--json",
                 "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert json.loads(captured.out)["verified"] is False and not out.exists()
    assert "--out: not written" in captured.err
