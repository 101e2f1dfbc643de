"""Roll-tracking regression of the test-bed: null changes pass, physical changes are caught.

Every regress run here compares ``experiment3`` (14 s, saturation, dead zone, pitch and yaw
steps, load; three kinds event-triggered plus the proposed controller time-triggered) with
the committed baseline ``tests/baselines/default.json`` (regenerate:
``etpc testbed regress --update --baseline tests/baselines/default.json --seeds 8``).
No test compares one chaotic run with a recorded number. Also: the statistics on synthetic
data, the physical keys, the baseline file, bad input, and the wiring test.
"""

import contextlib
import io
import json
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from etpc.cli import main
from etpc.runner import build_run, simulate_scenario
from etpc.scenario import load_raw, load_scenario
from etpc.simulate import LinearPlant
from etpc.testbed.experiments import make_plant, run_experiment
from etpc.testbed.metrics import METRICS
from etpc.testbed.regression import JITTERS, calibrate, holm, paired_test

BASELINE = Path(__file__).parent / "baselines" / "default.json"
MODELS = Path(__file__).parent.parent / "models"


def regress(*sets, scenario="experiment3", baseline=BASELINE):
    argv = ["testbed", "regress", scenario, "--baseline", str(baseline)]
    for s in sets:
        argv += ["--set", s]
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.fixture(scope="module")
def rk4_model(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rk4")
    for name in ("scene.xml", "hover3dof.xml"):
        text = (MODELS / name).read_text()
        (folder / name).write_text(text.replace('integrator="Euler"', 'integrator="RK4"'))
    assert 'integrator="RK4"' in (folder / "hover3dof.xml").read_text()
    return folder / "scene.xml"


# 16 initial-state jitters (all far below one encoder count, 7.7e-4 rad), a finer physics step,
# another integrator, and two total masses with the centre of mass left at the pivot
JITTER_NULLS = [f"plant.x0=[{a:g}, {b:g}]" for a, b in
                [(1e-6, 0), (-1e-6, 0), (1e-5, 0), (-1e-5, 0), (3e-6, 0), (-3e-6, 0),
                 (0, 1e-6), (0, -1e-6), (0, 1e-5), (0, -1e-5), (2e-6, 2e-6), (-2e-6, 2e-6),
                 (5e-6, -5e-6), (-5e-6, -5e-6), (7e-6, 1e-6), (-7e-6, -1e-6)]]
NULLS = JITTER_NULLS + ["testbed.physics_timestep=0.0005", "RK4", "testbed.mass=2.5",
                        "testbed.mass=3.2"]


POWER = ["testbed.thrust_constant=0.11286",      # K_f -5 %
         "testbed.arm_length=0.20685",           # l +5 %
         "testbed.roll_inertia=0.05796",         # J_r +5 %
         "testbed.motor_time_constant=0.055",    # +10 %
         "testbed.com_offset=0.002",             # 2 mm below the pivot
         "testbed.saturation=2.5"]


def _regress_captured(setting):
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        status = regress(setting)
    return status, out.getvalue()


@pytest.fixture(scope="module")
def verdicts(rk4_model):
    """Every null and power regress run, spread over the cores (each is independent)."""
    settings = {c: f"testbed.model={rk4_model}" if c == "RK4" else c for c in NULLS + POWER}
    workers = min(len(settings), os.cpu_count() or 1)
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
        done = dict(zip(settings, pool.map(_regress_captured, settings.values())))
    return done


@pytest.mark.slow
@pytest.mark.parametrize("change", NULLS)
def test_null_change_passes(change, verdicts):
    status, out = verdicts[change]
    assert status == 0, out
    assert out.splitlines()[-1].startswith("no regression")


@pytest.mark.slow
@pytest.mark.parametrize("change", POWER)
def test_physical_change_is_detected(change, verdicts):
    status, out = verdicts[change]
    assert status == 1, out
    assert out.splitlines()[-1].startswith("REGRESSION")


# --- the statistics, on synthetic data -------------------------------------------------------

def test_paired_test_is_the_t_test_without_margin():
    d = np.random.default_rng(0).normal(0.3, 1.0, 8)
    assert paired_test(d, 0.0)[2] == pytest.approx(stats.ttest_1samp(d, 0.0).pvalue)
    assert paired_test(d, abs(d.mean()))[2] == 1.0      # inside the margin: never a change


def test_holm_is_the_step_down_rule():
    rng = np.random.default_rng(1)
    for _ in range(200):
        p = rng.uniform(0, 0.01, 12) ** rng.uniform(0.5, 2)
        rejected, _ = holm(p, 0.01)
        expect = np.zeros(12, bool)
        for i, j in enumerate(np.argsort(p)):
            if p[j] > 0.01 / (12 - i):
                break
            expect[j] = True
        assert rejected.tolist() == expect.tolist()


def test_family_wise_rate_on_synthetic_nulls():
    """Paired t + Holm at 1 % over 48 correlated, skewed figures, N = 8, against the mean of
    4 baseline runs per seed: false alarms stay near or below 1 %; a 5-sd shift is seen.
    (p-values of all figures at once: ``paired_test`` with no margin is the t-test, above.)"""
    rng = np.random.default_rng(2)
    families, m, n = 4000, 48, 8
    seed_effect = rng.normal(0, 3, (families, n, 1, m))
    shared = rng.normal(0, 1, (families, n, 1 + JITTERS, 1))      # correlation between figures
    runs = seed_effect + rng.gamma(2.0, 1.0, (families, n, 1 + JITTERS, m)) + shared
    d = runs[:, :, 0] - runs[:, :, 1:].mean(axis=2)                 # (families, n, m)
    shifted = d.copy()
    shifted[:, :, 0] += 5 * np.sqrt(2 * (1 + 1 / JITTERS))
    alarms = found = 0
    for null, alt in zip(stats.ttest_1samp(d, 0.0, axis=1).pvalue,
                         stats.ttest_1samp(shifted, 0.0, axis=1).pvalue):
        alarms += holm(null, 0.01)[0].any()
        found += holm(alt, 0.01)[0][0]
    assert alarms / families < 0.015
    assert found / families > 0.5


# --- physical keys and calibration -----------------------------------------------------------

@pytest.mark.parametrize("key", ["roll_inertia", "pitch_inertia", "yaw_inertia"])
@pytest.mark.parametrize("factor", [0.9, 1.1])
def test_ten_percent_on_each_inertia_compiles(key, factor):
    for other in ("roll_inertia", "pitch_inertia", "yaw_inertia"):
        for f2 in (0.9, 1.1):
            default = load_scenario("experiment3")["testbed"]
            sets = {key: default[key] * factor}
            sets[other] = sets.get(other, default[other]) * f2
            scn = load_scenario("experiment3", [(f"testbed.{k}", repr(v))
                                                for k, v in sets.items()])
            make_plant(scn)


def test_triangle_violation_names_the_keys(capsys):
    assert main(["testbed", "experiment3", "--set", "testbed.roll_inertia=0.02"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "testbed.roll_inertia, testbed.pitch_inertia" in err and "triangle" in err


def test_physical_keys_reach_the_model():
    scn = load_scenario("experiment3")
    base = make_plant(scn)
    gains = {"roll": base.roll_gain, **base.hold_gains}
    for key, factor, expect in [("thrust_constant", 0.95, {"roll": 0.95, "pitch": 0.95}),
                                ("arm_length", 1.05, {"roll": 1.05, "pitch": 1.05}),
                                ("roll_inertia", 1.05, {"roll": 1 / 1.05}),
                                ("torque_constant", 1.05, {"yaw": 1.05})]:
        changed = load_scenario("experiment3", [(f"testbed.{key}",
                                                 repr(scn["testbed"][key] * factor))])
        plant = make_plant(changed)
        from etpc.testbed.plant import axis_gains
        now = axis_gains(plant.model)
        for axis, ratio in expect.items():
            assert now[axis] / gains[axis] == pytest.approx(ratio, rel=2e-3), (key, axis)


def test_calibration_is_kept_by_the_candidate():
    """A stored calibration meets K_f -5 % as hardware calibrated earlier would: K_s -5 %."""
    cal = calibrate(load_scenario("experiment3"), "proposed")
    assert isinstance(cal["testbed"]["mixer_scale"], float)
    assert isinstance(cal["testbed"]["yaw_gain"], float)
    before = make_plant(cal)
    after = make_plant(load_raw(cal, [("testbed.thrust_constant", "0.11286")]))
    assert after.ks / before.ks == pytest.approx(0.95, rel=1e-3)
    assert after.hold_gains == before.hold_gains
    fresh = make_plant(load_scenario("experiment3", [("testbed.thrust_constant", "0.11286")]))
    assert fresh.ks == pytest.approx(0.1)        # "auto" would have hidden the change


# --- the baseline file and bad input ---------------------------------------------------------

def test_committed_baseline_has_what_a_review_needs():
    data = json.loads(BASELINE.read_text())
    n = len(data["seeds"])
    assert n >= 8 and data["jitters"] == JITTERS
    assert {"etpc", "mujoco", "numpy", "python"} <= set(data["versions"])
    names = {run["scenario"] for run in data["runs"]}
    assert {"experiment1", "experiment2", "experiment3"} <= names
    for run in data["runs"]:
        assert len(run["model_sha256"]) == 64
        assert isinstance(run["scn"]["testbed"]["mixer_scale"], float)
        assert set(run["metrics"]) == set(METRICS)
        for values in run["metrics"].values():
            assert np.shape(values) == (n, JITTERS)
    assert BASELINE.stat().st_size < 300_000


def _means(data, scenario):
    return {run["label"]: {k: float(np.mean(v)) for k, v in run["metrics"].items()}
            for run in data["runs"] if run["scenario"] == scenario}


def test_recorded_ensembles_show_fig9_and_table5():
    """Means over 8 seeds x 4 jitters of the committed baseline, not one run."""
    data = json.loads(BASELINE.read_text())
    e1 = _means(data, "experiment1")
    free, nocomp, prop = e1["delayfree"], e1["nocomp"], e1["proposed"]
    assert prop["roll_iae"] < 1.25 * free["roll_iae"] < 1.25 * nocomp["roll_iae"]
    assert nocomp["overshoot"] > 4 * prop["overshoot"]
    assert nocomp["sc_rate"] > 2 * prop["sc_rate"]
    assert prop["steady_state_error"] < 2 * 2 * np.pi / 8192      # two encoder counts
    e2 = list(_means(data, "experiment2").values())
    assert e2[0]["ca_rate"] > e2[1]["ca_rate"] > e2[2]["ca_rate"]
    assert e2[2]["roll_iae"] > e2[0]["roll_iae"]


@pytest.mark.parametrize("argv, words", [
    (["--seeds", "2"], "--seeds"),
    (["--seeds", "99"], "--seeds"),
    (["--set", "testbed.thrust_constant=-1"], "testbed.thrust_constant"),
    (["--set", "testbed.nonsense=1"], "testbed.nonsense"),
    (["experiment9"], "SCENARIO"),
])
def test_bad_input_is_one_line_and_status_2(argv, words, capsys):
    assert main(["testbed", "regress", "--baseline", str(BASELINE), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err


def test_bad_baseline_and_update_write_nothing(tmp_path, capsys):
    bad = tmp_path / "b.json"
    bad.write_text("{not json")
    assert main(["testbed", "regress", "--baseline", str(bad)]) == 2
    assert "--baseline" in capsys.readouterr().err
    out = tmp_path / "new.json"
    assert main(["testbed", "regress", "experiment3", "--update", "--baseline", str(out),
                 "--set", "testbed.yaw_inertia=0.05"]) == 2
    assert "testbed.yaw_inertia" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == [bad]


# --- wiring ----------------------------------------------------------------------------------

def test_ensemble_members_run_batched_equal_serial_runs():
    """_run_members (batched test-bed) gives each member's single run bit for bit, telemetry
    included, on the experiment with saturation, dead zone and pitch/yaw steps."""
    from etpc.testbed.experiments import simulate_testbed
    from etpc.testbed.regression import _run_members, member_scenarios
    members = member_scenarios(load_scenario("experiment3"), [0, 1, 2], 0)
    batch = _run_members(members, "proposed")
    assert batch[0].summary["iae"] != batch[1].summary["iae"]
    assert np.abs(batch[0].log["joints"][:, :2]).max() > 0.05        # pitch/yaw steps act
    assert np.abs(batch[0].log["motors"]).max() == 10.0              # saturation reached
    for scn, member in zip(members, batch):
        serial = simulate_testbed(scn, "proposed")
        assert serial.summary == member.summary
        assert serial.log.keys() == member.log.keys()
        for key, val in serial.log.items():
            np.testing.assert_array_equal(member.log[key], val, err_msg=key)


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
