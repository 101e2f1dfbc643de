"""Lemma 2 (docs/theory.md, section 9.1) and Corollary 1 (section 9.2): M_S reproduces the
simulated loop exactly."""

import numpy as np
import pytest

from etpc.design.interconnection import interconnected_model
from etpc.design.signals import lemma2_signals, replay
from etpc.runner import build_run, gains_from
from etpc.scenario import load_scenario
from etpc.simulate import LinearPlant, closed_loop

COMMON = [("disturbance.steps", "[[0.0, -0.2]]"), ("disturbance.unknown_amplitude", "0.0"),
          ("reference.kind", '"constant"'), ("reference.value", "0.0"),
          ("controller.kind", '"proposed"'), ("controller.applied_inputs", '"oracle"')]
CASES = {
    # SC delay varies (with disorder), CA constant: w_d vanishes (τ_CA = 0).
    "example1": [("network.sc.delay", "[1, 3]"), ("run.duration", "30.0")],
    # Both links vary per packet, so every channel (w_d, η, ρ̃, ν) is active.
    "example2": [("network.sc.delay", "{kind='uniform', low=1, high=6, hold=1}"),
                 ("network.ca.delay", "{kind='uniform', low=1, high=6, hold=2}"),
                 ("run.duration", "6.0"), ("plant.x0", "[0.1, -0.2]")],
}


def simulate(name, seed, variant=()):
    rng = np.random.default_rng(seed)
    sigmas = [("trigger.sigma_u", repr(rng.uniform(1e-3, 2e-2))),
              ("trigger.sigma_y", repr(rng.uniform(1e-4, 1e-2))), ("run.seed", str(seed))]
    scn = load_scenario(name, COMMON + CASES[name] + sigmas)
    parts = build_run(scn, "proposed")
    res = closed_loop(LinearPlant(parts.plant, parts.x0), parts.controller,
                      parts.sensor_trigger, parts.sc_link, parts.ca_link, parts.signals)
    ms = interconnected_model(parts.plant, gains_from(scn), parts.sc_link.bounds,
                              parts.ca_link.bounds, scn["trigger"]["sigma_u"],
                              scn["trigger"]["sigma_y"], variant=variant)
    # Step-type exosystem (A_w = C_w = 1): χ_k = ω_k = w_k since ω_u = 0.
    return res, ms, lemma2_signals(ms, res.log, res.log["w"])


def errors(ms, sig):
    rep = replay(ms, sig)
    s = sig["start"]
    scale = max(1.0, np.abs(sig["xi"]).max())
    return {key: np.abs(rep[key][s:] - sig[key][s:]).max() / scale
            for key in ("xi", "ybar", "ys")}


@pytest.mark.parametrize("name,seed", [("example1", 1), ("example1", 2), ("example2", 1),
                                       ("example2", 2)])
def test_ms_reproduces_the_simulated_trajectory(name, seed):
    res, ms, sig = simulate(name, seed)
    summary = res.summary
    assert summary["stable"] and summary["delay_bound_violations"] == 0
    # Event triggering is really active on both links, and the delays really vary.
    assert 0.05 < summary["sc_rate"] < 1 and 0.05 < summary["ca_rate"] < 1
    d = sig["d"][sig["start"]:]
    assert d.min() < d.max()
    err = errors(ms, sig)
    assert max(err.values()) < 1e-9, err


@pytest.mark.parametrize("variant", ["gamma1_sign", "rho_tau", "u_row_zero"])
def test_printed_forms_are_refuted(variant):
    _, ms, sig = simulate("example2", 1, (variant,))
    assert max(errors(ms, sig).values()) > 1e-4


def test_pi_fir_matches_the_artstein_sums():
    """Π_k from the taps of (67) equals Γ₁ u_{k−1} − (Φ_k(h_1) + Φ_k(h_2)) (66)."""
    _, ms, sig = simulate("example2", 3)
    taps = ms.structure.taps
    u_d = sig["u_d"]
    Pi = np.zeros_like(sig["Pi"])
    for f in range(1, len(taps) + 1):
        Pi[f:] += u_d[:-f] @ taps[f - 1].T
    assert np.allclose(Pi, sig["Pi"], atol=1e-12)
    # μ is the H∞ norm of that FIR: no input of the run is amplified more.
    assert np.linalg.norm(Pi) <= ms.structure.mu * np.linalg.norm(u_d) * (1 + 1e-9)
    # ... and it is attained: the FIR's frequency response on a dense grid (numpy, not
    # design.hinf) peaks at μ.
    lags = np.arange(1, len(taps) + 1)
    resp = np.tensordot(np.exp(-1j * np.outer(np.linspace(0, np.pi, 20001), lags)), taps, 1)
    assert np.linalg.norm(resp, 2, axis=(1, 2)).max() == pytest.approx(ms.structure.mu,
                                                                        rel=1e-6)


def test_mu_of_example1_is_the_norm_of_its_single_tap():
    """h^CA = (2, 2): Π_k = A⁻¹B u_{d,k−1} (docs/theory.md, section 4), so μ = ‖A⁻¹B‖₂ exactly."""
    scn = load_scenario("example1")
    parts = build_run(scn, "proposed")
    ms = interconnected_model(parts.plant, gains_from(scn), (2, 2), (2, 2), 1e-3, 1e-3)
    p = parts.plant
    assert ms.structure.mu == pytest.approx(np.linalg.norm(np.linalg.solve(p.A, p.B), 2),
                                            rel=1e-12)


@pytest.mark.parametrize("name", ["example1", "example2"])
def test_corollary1_eigenvalues(name):
    scn = load_scenario(name, [("network.sc.delay", "[1, 5]")])
    parts = build_run(scn, "proposed")
    ms = interconnected_model(parts.plant, gains_from(scn), parts.sc_link.bounds,
                              parts.ca_link.bounds, 1e-3, 1e-3)
    p, g = parts.plant, ms
    expected = np.concatenate([np.linalg.eigvals(p.A + p.B @ g.K),
                               np.linalg.eigvals(p.A_aug - g.L @ p.C_aug), np.zeros(p.m)])
    for A_d in ms.blocks["A"]:
        got = np.linalg.eigvals(A_d)
        # Match each expected eigenvalue to its nearest computed one.
        dist = np.abs(got[:, None] - expected[None, :])
        assert np.sort(dist.min(axis=0)).max() < 1e-6
        assert np.sort(dist.min(axis=1)).max() < 1e-6
