"""The Python API: Scenario (typed, one validation, TOML round trip), simulate -> Response in
python-control's conventions, robust scenario loading, and README's Python block."""

import dataclasses
import doctest
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import etpc
from etpc import Scenario, ScenarioError
from etpc.api import SECTIONS
from etpc.response import Response
from etpc.scenario import SCHEMA, builtin_scenarios, load_scenario

ROOT = Path(__file__).parent.parent
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))


def _etpc(*args):
    return subprocess.run([sys.executable, "-m", "etpc", *args], capture_output=True, text=True,
                          env=ENV)


def test_simulate_gives_the_iae_of_the_cli():
    """The done-when of the API: the same runs as ``etpc simulate example2 --json``."""
    out = _etpc("simulate", "example2", "--json")
    assert out.returncode == 0, out.stderr
    cli = json.loads(out.stdout)["runs"]
    r = etpc.simulate(etpc.Scenario.load("example2"))
    assert list(r.runs) == list(cli) == ["delayfree", "nocomp", "proposed"]
    for kind, summary in cli.items():
        # the same code path on the same seed: bit-identical, not merely close
        assert r.runs[kind].summary["iae"] == summary["iae"], kind
        assert r.runs[kind].summary["sc_transmissions"] == summary["sc_transmissions"]


def test_section_dataclasses_list_exactly_the_schema_keys():
    for key, section in SECTIONS.items():
        names = {section._toml_names.get(f.name, f.name) for f in dataclasses.fields(section)}
        if key == "network":
            assert names == set(SCHEMA["network"])
            continue
        assert names == set(SCHEMA[key]), key
    top = {f.name for f in dataclasses.fields(Scenario)}
    assert top - {"extensions"} == set(SECTIONS) | {"name", "description"}


@pytest.mark.parametrize("name", sorted(builtin_scenarios()))
def test_every_builtin_round_trips_through_toml(name, tmp_path):
    s = Scenario.load(name)
    assert s.to_dict() == load_scenario(name)  # one validation: the same dict
    again = Scenario.loads(s.dumps())
    assert again == s
    path = tmp_path / "s.toml"
    s.dump(path)
    assert Scenario.load(path) == s
    assert [p.name for p in tmp_path.iterdir()] == ["s.toml"]  # no temporary file left


def test_scenario_is_frozen_and_typed():
    s = Scenario.load("example2")
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.trigger.sigma_u = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        s.network.sc.delay["low"] = 3  # type: ignore[index]
    assert isinstance(s.plant.A, tuple) and s.plant.A[0] == (1.0, 0.01)
    assert s.plant.dt == s.plant.Ts == 0.01
    assert s.controller.kind == ("delayfree", "nocomp", "proposed")
    assert set(s.extensions) >= {"design", "testbed"}
    assert s.extensions["design"]["beta"] == 0.996


def test_overrides_go_through_the_one_validation():
    s = Scenario.load("example2", [("trigger.sigma_u", "0.1"), ("run.seed", 4)])
    assert (s.trigger.sigma_u, s.run.seed) == (0.1, 4)
    assert s.override({"controller.kind": "proposed"}).controller.kind == ("proposed",)
    with pytest.raises(ScenarioError, match=r"^trigger.sigma_u: got -1; accepts a number >= 0$"):
        Scenario.load("example2", {"trigger.sigma_u": -1})
    with pytest.raises(ScenarioError, match="unknown key 'trigger.sigma'"):
        Scenario.load("example2", {"trigger.sigma": 0.1})
    with pytest.raises(ScenarioError, match="plant.Ts: got 0; accepts a number > 0"):
        s.replace(plant=dataclasses.replace(s.plant, dt=0))


def test_response_follows_python_control_conventions():
    s = Scenario.load("example2", {"run.duration": 1.0})
    r = etpc.simulate(s, kinds=["proposed"])
    run = r.runs["proposed"]
    log = run.log
    assert run.y.shape == (1, 100) and np.array_equal(run.y, log["y_s"].T)
    assert np.array_equal(run.u, log["u_applied"].T) and np.array_equal(run.x, log["x"].T)
    assert np.array_equal(run.t, np.arange(100) * 0.01) and run.time is run.t
    assert run.outputs.shape == (100,) and run.states.shape == (2, 100)  # SISO squeeze
    assert etpc.simulate(s, ["proposed"], squeeze=False).runs["proposed"].outputs.shape \
        == (1, 100)
    t, y = run
    assert t is run.t and np.array_equal(y, run.outputs)
    # one kind: the Response is that run, no trace index
    assert r.ntraces == 0 and np.array_equal(r.y, run.y) and r.summary == {"proposed":
                                                                         run.summary}
    assert run.success and run.message is None


def test_several_kinds_are_traces_padded_after_an_early_stop():
    s = Scenario.load("example2", {"run.duration": 1.0})
    short = etpc.simulate(s.override({"run.duration": 0.5}), ["nocomp"]).runs["nocomp"]
    full = etpc.simulate(s, ["proposed"]).runs["proposed"]
    r = Response(s, {"proposed": full, "nocomp": short})
    assert r.ntraces == 2 and r.trace_labels == ["proposed", "nocomp"]
    assert r.y.shape == (1, 2, 100) and r.outputs.shape == (2, 100)
    assert r.x.shape == (2, 2, 100)
    assert np.array_equal(r.y[:, 0], full.y)
    assert np.array_equal(r.y[:, 1, :50], short.y) and np.isnan(r.y[:, 1, 50:]).all()


def test_simulate_refuses_a_kind_the_scenario_does_not_list():
    s = Scenario.load("example2", {"controller.kind": "proposed"})
    with pytest.raises(ValueError, match="kinds: 'nocomp' is not among controller.kind"):
        etpc.simulate(s, ["nocomp"])


# --- robust loading: one line naming the file or the key, exit 2, never a traceback --------

def _write(path, data):
    path.write_bytes(data)
    return path


EXAMPLE2 = (ROOT / "etpc" / "scenarios" / "example2.toml").read_text()


@pytest.mark.parametrize("content, message", [
    (b'name = "caf\xe9"\n', "not a UTF-8 text file"),
    (bytes(range(256)), "not a UTF-8 text file"),
    (b"a\x00b = 1\n", "not valid TOML"),
    (b"x = " + b"[" * 3000 + b"]" * 3000 + b"\n", "nested too deeply"),
    (EXAMPLE2.replace("duration = 60.0", "duration = 1" + "0" * 400).encode(),
     "run.duration: got 1000"),
    (EXAMPLE2.replace("duration = 60.0", "duration = 1" + "0" * 5000).encode(),
     "not a usable TOML file"),
])
def test_bad_scenario_files_give_one_line(tmp_path, content, message):
    path = _write(tmp_path / "bad.toml", content)
    with pytest.raises(ScenarioError, match=message):
        Scenario.load(path)
    out = _etpc("simulate", str(path))
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.count("\n") == 1 and message.split(":")[0] in out.stderr
    assert "Traceback" not in out.stderr and len(out.stderr) < 400


@pytest.mark.parametrize("override, message", [
    ("trigger.sigma_u=" + "[" * 3000 + "]" * 3000, "--set trigger.sigma_u: value"),
    ("run.duration=1" + "0" * 400, "run.duration: got 1000"),
    ("run.seed=1" + "0" * 5000, "--set run.seed: bad value"),
    ("plant.A=[[1e400]]", "plant.A: got [[inf]]"),
    ("plant.A=" + "[" * 200 + "1" + "]" * 200, "plant.A: got"),
    (".".join(["a"] * 3000) + "=1", "unknown key 'a'"),
])
def test_bad_overrides_give_one_line(override, message):
    out = _etpc("simulate", "example2", "--set", override)
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.count("\n") == 1 and message in out.stderr, out.stderr[:300]
    assert "Traceback" not in out.stderr and len(out.stderr) < 400


def test_a_folder_or_missing_file_is_named(tmp_path):
    (tmp_path / "dir.toml").mkdir()
    for path in (tmp_path / "dir.toml", tmp_path / "missing.toml"):
        with pytest.raises(ScenarioError, match="SCENARIO: no file"):
            Scenario.load(path)


def test_readme_python_block_runs():
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Python\n", 1)[1].split("\n## ", 1)[0]
    block = section.split("```python\n", 1)[1].split("```", 1)[0]
    test = doctest.DocTestParser().get_doctest(block, {}, "README", "README.md", 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    runner.run(test)
    assert runner.summarize(verbose=False).attempted >= 5
    assert runner.failures == 0


# --- etpc.checks: one rule each, messages naming what the caller calls the value ----------

def test_checks_name_the_argument_or_the_key():
    from etpc import checks
    with pytest.raises(ValueError, match=r"^sigma: expected a finite number >= 0, got -0.1$"):
        checks.sigma(-0.1, "sigma")
    with pytest.raises(ValueError, match=r"^trigger.sigma_y: expected a finite number >= 0"):
        checks.sigma(float("nan"), "trigger.sigma_y")
    for bad in (True, "0.1", None, float("inf"), 10**400):
        with pytest.raises(ValueError, match="^p: expected a finite number in \\[0, 1\\]"):
            checks.probability(bad, "p")
    assert checks.probability(np.float64(0.5), "p") == 0.5 and checks.whole(np.int64(3), "n") == 3
    with pytest.raises(ValueError, match=r"^n: expected a whole number in \[1, 4\], got 5$"):
        checks.whole(5, "n", 1, 4)
    for bad in ([1], [1, 2, 3], [2, 1], [-1, 2], [0.5, 1], [True, 2], "12", 3):
        with pytest.raises(ValueError, match="^bounds: expected two whole numbers"):
            checks.delay_bounds(bad, "bounds")
    assert checks.delay_bounds(np.array([1, 3]), "bounds") == (1, 3)
    with pytest.raises(ValueError, match="^omega: expected a symmetric positive definite 2x2"):
        checks.positive_definite([[1, 0], [0, 0]], "omega", 2)
    with pytest.raises(ValueError, match="^K: expected shape 1x2, got 1x3$"):
        checks.matrix([1, 2, 3], "K", 1, 2)
    with pytest.raises(ValueError, match="^units: expected one of 'raw', 'deg', got 'rad'$"):
        checks.choice("rad", "units", ("raw", "deg"))
    with pytest.raises(ValueError, match="^flag: expected one of 1, 2, got True$"):
        checks.choice(True, "flag", (1, 2))


def test_a_callers_error_class_is_raised():
    from etpc import checks
    from etpc.model import ModelError
    with pytest.raises(ModelError, match="^dt: expected a finite number > 0, got 0$"):
        checks.number(0, "dt", 0.0, lo_open=True, error=ModelError)


def test_long_values_are_abbreviated_in_messages():
    with pytest.raises(ScenarioError) as info:
        Scenario.load("example2", {"trigger.sigma_u": list(range(10000))})
    assert len(str(info.value)) < 200 and "..." in str(info.value)
