"""The MuJoCo plant adapter: motors, encoders, mixer, modes, and the safety stops."""

import math

import numpy as np
import pytest

from etpc.scenario import ScenarioError, load_scenario
from etpc.testbed.model import TestbedError, compile_model, steps_per_sample
from etpc.testbed.plant import HoverPlant, Mixer, motor_voltage, quantize


def _tb(*overrides):
    return load_scenario("experiment1", list(overrides))["testbed"]


def test_motor_dead_zone_and_saturation():
    volts = (-12, -10, -0.6, -0.5, -0.2, 0, 0.49, 0.5, 3, 11)
    expected = [-10, -10, -0.6, -0.5, 0, 0, 0, 0.5, 3, 10]
    assert [motor_voltage(v, 0.5, 10.0) for v in volts] == expected


def test_encoder_quantization():
    q = 2 * math.pi / 8192
    angles = np.linspace(-0.3, 0.3, 1001)
    y = np.array([quantize(a, 8192) for a in angles])
    assert np.max(np.abs(y - angles)) <= q / 2 + 1e-15
    assert np.allclose(np.round(y / q), y / q)


def test_mixer_differentials():
    v_f, v_b, v_l, v_r = Mixer(0.3, 2.0).voltages(1.5, 0.4, -0.8)
    assert v_r - v_l == pytest.approx(0.3 * 1.5)
    assert v_f - v_b == pytest.approx(0.4)
    assert v_r + v_l - v_f - v_b == pytest.approx(-0.8)
    assert (v_f + v_b + v_l + v_r) / 4 == pytest.approx(2.0)


def test_roll_gain_from_the_model_and_mixer_scale():
    plant = HoverPlant(_tb(), 0.01)
    # K_f l / J_r with the manual's numbers; the model computes it from its own actuators
    assert plant.roll_gain == pytest.approx(0.1188 * 0.197 / 0.0552, rel=1e-3)
    assert plant.ks == pytest.approx(0.1)
    unit = HoverPlant(_tb(("testbed.mixer_scale", "1")), 0.01)
    assert unit.ks == pytest.approx(unit.roll_gain)


def test_open_loop_roll_follows_ks():
    """A constant differential gives θ = K_s u t²/2 while pitch and yaw stay held."""
    plant = HoverPlant(_tb(("testbed.motor_time_constant", "0"), ("testbed.damping", "0")), 0.01)
    for _ in range(100):
        plant.advance(np.array([1.0]), np.array([0.0]))
    assert plant.state[0] == pytest.approx(0.1 * 1.0 ** 2 / 2, rel=0.02)
    yaw, pitch, roll = plant.telemetry()["joints"]
    assert abs(yaw) < 1e-6 and abs(pitch) < 1e-6 and roll == plant.state[0]
    assert plant.encoders() == [0, 0, round(roll * 8192 / (2 * math.pi))]
    assert plant.output()[0][0] == plant.encoders()[2] * 2 * math.pi / 8192


def test_disturbance_enters_like_the_command():
    a = HoverPlant(_tb(), 0.01)
    b = HoverPlant(_tb(), 0.01)
    for _ in range(50):
        a.advance(np.array([1.0]), np.array([-2.5]))
        b.advance(np.array([-1.5]), np.array([0.0]))
    assert np.array_equal(a.state, b.state)


def test_telemetry_after_dead_zone_and_saturation():
    plant = HoverPlant(_tb(("testbed.bias_voltage", "0")), 0.01)
    plant.advance(np.array([100.0]), np.array([0.0]))
    tel = plant.telemetry()
    assert set(tel) == {"motors", "joints"} and len(tel["joints"]) == 3
    _, _, left, right = tel["motors"]
    assert (left, right) == (-10.0, 10.0)
    plant.advance(np.array([1.0]), np.array([0.0]))     # 0.118 V per side: inside ±0.5 V
    assert plant.telemetry()["motors"][2:] == [0.0, 0.0]


def test_locked_modes_remove_the_joints():
    both = HoverPlant(_tb(("testbed.pitch_mode", "locked"), ("testbed.yaw_mode", "locked")), 0.01)
    assert both.model.nq == 1
    assert both.telemetry()["joints"][:2] == [0.0, 0.0]
    assert HoverPlant(_tb(("testbed.yaw_mode", "locked")), 0.01).model.nq == 2


def test_physics_step_must_divide_ts():
    assert steps_per_sample(0.0005, 0.01) == 20
    with pytest.raises(TestbedError, match="physics_timestep: 0.0007 s does not divide"):
        compile_model(_tb(("testbed.physics_timestep", "0.0007")), 0.01)


def test_model_load_failure_names_file_and_mujoco_error(tmp_path):
    bad = tmp_path / "broken.xml"
    bad.write_text("<mujoco><worldbody><geom type='boxx'/></worldbody></mujoco>")
    with pytest.raises(TestbedError, match=r"broken.xml: MuJoCo could not load it: .*boxx"):
        compile_model(_tb(("testbed.model", f'"{bad}"')), 0.01)
    other = tmp_path / "other.xml"
    other.write_text("<mujoco><worldbody/></mujoco>")
    with pytest.raises(TestbedError, match="needs joints yaw, pitch, roll"):
        compile_model(_tb(("testbed.model", f'"{other}"')), 0.01)


def test_nan_and_range_stop_with_reason(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)                  # MuJoCo logs its NaN warning to the cwd
    plant = HoverPlant(_tb(), 0.01)
    assert plant.check(1e3) is None
    plant.data.qvel[0] = float("nan")           # yaw: the roll joint is not the one hit
    plant.advance(np.array([0.0]), np.array([0.0]))
    assert "the physics state is not finite (MuJoCo found NaN" in plant.check(1e3)
    tilted = HoverPlant(_tb(), 0.01, x0=[math.radians(37), 1.0])
    tilted.advance(np.array([0.0]), np.array([0.0]))
    assert "left the mechanical range ±37.5 deg" in tilted.check(1e3)
    with pytest.raises(TestbedError, match="plant.x0"):
        HoverPlant(_tb(), 0.01, x0=[0.0, 0.0, 0.0])


def test_testbed_keys_are_checked():
    with pytest.raises(ScenarioError, match="testbed.pitch_mode"):
        _tb(("testbed.pitch_mode", "free"))
    with pytest.raises(ScenarioError, match="unknown key 'testbed.colour'"):
        _tb(("testbed.colour", "3"))


def _same_run(a, b):
    assert a.summary == b.summary
    assert a.log.keys() == b.log.keys()
    for key in a.log:
        np.testing.assert_array_equal(a.log[key], b.log[key], err_msg=key)


class _Watcher:
    """An observer that needs the log: the loop then goes sample by sample through
    HoverPlant.output/advance instead of the compiled test-bed loop."""

    def __init__(self):
        self.samples = 0

    def on_sample(self, k, log):
        self.samples += 1

    def on_close(self, result):
        pass


def test_batch_members_equal_single_runs_and_the_per_sample_path():
    from etpc.runner import simulate_scenario
    from etpc.testbed.batch import simulate_testbed_batch
    from etpc.testbed.experiments import make_plant, simulate_testbed
    base = [("run.duration", "3"), ("network.sc.loss", "{kind='bernoulli', p=0.2}"),
            ("network.sc.max_consecutive_losses", "2"),
            ("testbed.pitch_steps", "[[0.5, 4.0]]"), ("testbed.yaw_steps", "[[1.0, -6.0]]"),
            ("disturbance.unknown_amplitude", "0.2")]     # seeded, like the links
    scns = [load_scenario("experiment1", base + [("run.seed", str(s))]) for s in (0, 1, 2)]
    scns.append(load_scenario("experiment1", base + [("trigger.sigma_u", "0.1")]))  # own batch
    scns.append(load_scenario("experiment1", base + [("testbed.damping", "0.01")]))
    batch = simulate_testbed_batch(scns, "proposed")
    assert batch[0].summary["iae"] != batch[1].summary["iae"]
    for scn, member in zip(scns, batch):
        _same_run(simulate_testbed(scn, "proposed"), member)
    # the pitch/yaw set-points act and the telemetry sees them
    yaw, pitch = batch[0].log["joints"][-1, :2]
    assert pitch > math.radians(2.0) and yaw < math.radians(-2.0)
    assert batch[0].log["motors"].shape == (300, 4)
    watcher = _Watcher()
    plant = make_plant(scns[0])
    plant.keep_telemetry(300)
    stepwise = simulate_scenario(scns[0], "proposed", [watcher], plant_sim=plant)
    plant.attach_telemetry(stepwise)
    assert watcher.samples == 300
    _same_run(stepwise, batch[0])


def test_encoders_are_mjcf_sensors_a_rollout_returns():
    """The encoders are <jointpos> sensors: a rollout's sensordata row i is the hinge angles of
    state row i − 1 (row 0: the initial state) exactly; a locked joint's encoder goes with it."""
    import mujoco
    from mujoco import rollout
    scn = load_scenario("experiment3")
    model = compile_model(scn["testbed"], scn["plant"]["Ts"])
    data = mujoco.MjData(model)
    data.qpos[:] = [0.01, -0.02, 0.03]
    data.qvel[:] = [0.1, 0.2, -0.3]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    init = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, init, spec)
    state, sensors = rollout.rollout(model, data, init, np.tile([2.5, 2.0, 1.5, 3.0], (40, 1)))
    qpos = state[0, :, 1:1 + model.nq]  # FULLPHYSICS: time, qpos, qvel, ...
    names = [model.sensor(i).name for i in range(model.nsensor)]
    assert names == ["yaw_encoder", "pitch_encoder", "roll_encoder"]
    assert np.array_equal(sensors[0, 0], [0.01, -0.02, 0.03])
    assert np.array_equal(sensors[0, 1:], qpos[:-1])
    assert np.ptp(sensors[0, :, 2]) > 0  # the roll moved: the check compares moving angles
    locked = load_scenario("experiment1", [("testbed.pitch_mode", "locked"),
                                           ("testbed.yaw_mode", "locked")])
    model = compile_model(locked["testbed"], locked["plant"]["Ts"])
    assert [model.sensor(i).name for i in range(model.nsensor)] == ["roll_encoder"]


def test_stage_timers_are_back_after_a_compiled_run():
    """The compiled loop runs without MuJoCo's stage timers (they only profile); afterwards the
    bindings' timer works again for everyone else in the process."""
    import mujoco

    from etpc.testbed.batch import simulate_testbed_batch
    scns = [load_scenario("experiment1", [("run.duration", "0.5"), ("run.seed", str(s))])
            for s in (0, 1)]
    simulate_testbed_batch(scns, "proposed", threads=2)
    plant = HoverPlant(_tb(), 0.01)
    step = int(mujoco.mjtTimer.mjTIMER_STEP)
    mujoco.mj_step(plant.model, plant.data)
    assert plant.data.timer[step].duration > 0


@pytest.mark.parametrize("friction", ["0", "0.002"])
def test_physics_model_runs_exactly_like_the_whole_mjcf(tmp_path, friction):
    """The model the loop steps leaves out what only drawing uses, and away from the stops it
    steps with constraints off; a run equals one on the whole MJCF, and one through the
    per-sample path (always the whole constraint stage), bit for bit, with the pitch driven
    into its stop (and dry friction acting); also on a variant whose pitch link takes its mass
    from a non-colliding geom (MuJoCo keeps that inertia)."""
    from etpc.runner import simulate_scenario
    from etpc.testbed.model import MODELS_DIR
    xml = (MODELS_DIR / "hover3dof.xml").read_text()
    token = '<inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>'
    assert token in xml
    variant = tmp_path / "hover-geom-mass.xml"
    variant.write_text(xml.replace(token, '<geom class="visual" type="sphere" size="0.01" '
                                          'mass="0.01"/>'))
    hard = [("run.duration", "4"), ("testbed.friction", friction),
            ("testbed.pitch_steps", "[[0.5, 45.0]]")]           # beyond the ±37.5° stop
    for extra in ([], [("testbed.model", f'"{variant}"')]):
        scn = load_scenario("experiment1", hard + extra)
        tb, Ts = scn["testbed"], scn["plant"]["Ts"]
        lean = HoverPlant(tb, Ts)
        whole = HoverPlant(tb, Ts, model=compile_model(tb, Ts))
        stepwise = HoverPlant(tb, Ts)
        assert lean.model.ngeom < whole.model.ngeom and lean.model.ncam == 0
        assert (lean._free is lean.model) == (friction != "0")
        runs = [simulate_scenario(scn, "proposed", plant_sim=p) for p in (lean, whole)]
        runs.append(simulate_scenario(scn, "proposed", [_Watcher()], plant_sim=stepwise))
        _same_run(runs[0], runs[1])
        _same_run(runs[0], runs[2])
        assert lean.data.qpos[1] > math.radians(37.5)          # the pitch stop acted
        assert lean.data.nefc > 0
        assert np.array_equal(lean.data.qpos, whole.data.qpos)


def test_scene_data_poses_the_drawn_model_as_the_plant():
    plant = HoverPlant(_tb(), 0.01, x0=[0.2, 0.0])
    data = plant.scene_data()
    assert plant.scene_model.ngeom == 22 and plant.scene_model.body("setpoint").mocapid[0] == 0
    assert np.array_equal(data.qpos, plant.data.qpos)
    frame = plant.scene_model.body("frame").id
    assert np.isclose(data.xquat[frame][0], math.cos(0.1))       # the frame drawn rolled
