"""Identification of the test-bed's roll model (`etpc testbed identify`)."""

import json

import numpy as np
import pytest

from etpc.cli import main
from etpc.scenario import load_scenario
from etpc.testbed.identify import _double_integral_zoh, fit_roll_model, multisine, zoh

A36 = np.array([[1.0, 0.01], [0.0, 1.0]])
B36 = np.array([[0.0], [0.001]])


def test_fit_recovers_a_known_model():
    """Data from the exact ZOH model with damping, stiffness and a lag: parameters come back."""
    Ts, ks, c, kappa, tau = 0.01, 0.2, 0.3, 0.8, 0.04
    t = np.arange(3000) * Ts
    u = multisine(t)
    lagged = np.zeros_like(u)                  # first-order lag, exact for a ZOH input
    a = np.exp(-Ts / tau)
    for k in range(1, len(u)):
        lagged[k] = a * lagged[k - 1] + (1 - a) * u[k - 1]
    A, B = zoh(ks, c, kappa, Ts / 10)
    x, y = np.zeros(2), np.zeros(len(u))
    for k in range(len(u)):
        y[k] = x[0]
        for i in range(10):                    # the lag evolves inside the sample too
            frac = np.exp(-(i + 0.5) * Ts / 10 / tau)
            x = A @ x + B[:, 0] * (u[k] + (lagged[k] - u[k]) * frac)
    est = fit_roll_model(y, u, Ts)
    assert est["ks"] == pytest.approx(ks, rel=0.01)
    assert est["c"] == pytest.approx(c, rel=0.05)
    assert est["kappa"] == pytest.approx(kappa, rel=0.05)
    assert est["tau"] == pytest.approx(tau, rel=0.1)
    assert est["fit"] > 99


def test_zoh_of_the_double_integrator():
    A, B = zoh(0.1, 0.0, 0.0, 0.01)
    assert np.allclose(A, A36) and np.allclose(B, [[0.1 * 0.01 ** 2 / 2], [0.001]])
    u = np.ones(11)
    assert _double_integral_zoh(u, 0.1)[-1] == pytest.approx(0.5)


def test_identify_cli_matches_39_and_36(capsys):
    assert main(["testbed", "identify", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert {"ks", "A", "B", "fit"} <= set(res)
    assert res["ks"] == pytest.approx(0.1, rel=0.05)            # (39)
    assert np.allclose(res["A"], A36, atol=1e-3)                 # (36)
    assert np.allclose(res["B"], B36, atol=2e-5, rtol=0.05)
    assert res["fit"] > 95 and res["stop_reason"] is None
    assert res["tau"] == pytest.approx(load_scenario("experiment1")["testbed"]
                                       ["motor_time_constant"], rel=0.2)


def test_identify_physical_mixer_and_pendulum(capsys):
    assert main(["testbed", "identify", "--json", "--set", "testbed.mixer_scale=1",
                 "--set", "testbed.com_offset=0.002"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["ks"] == pytest.approx(0.1188 * 0.197 / 0.0552, rel=0.05)
    assert res["kappa"] == pytest.approx(2.85 * 9.81 * 0.002 / 0.0552, rel=0.05)


def test_identify_rejects_run_outputs(capsys):
    assert main(["testbed", "identify", "--video", "x.mp4"]) == 2
    assert "--video does not apply" in capsys.readouterr().err
