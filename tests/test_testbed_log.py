"""MuJoCo's warnings go through Python's warnings, never into MUJOCO_LOG.TXT in the cwd."""

import os
import subprocess
import sys

import pytest

pytest.importorskip("mujoco")

ENV = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))

# An unstable simulation: MuJoCo warns about a NaN in qpos on the first step.
CODE = """
import sys, warnings, mujoco
from etpc.testbed import model
if sys.argv[1] == "routed":
    model.route_mujoco_warnings()
m = mujoco.MjModel.from_xml_string(
    '<mujoco><worldbody><body><freejoint/><geom size=".1"/></body></worldbody></mujoco>')
d = mujoco.MjData(m)
d.qpos[0] = float("nan")
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    mujoco.mj_step(m, d)
print(len([w for w in caught if issubclass(w.category, model.MujocoWarning)]))
"""


def _run(mode, cwd):
    out = subprocess.run([sys.executable, "-c", CODE, mode], capture_output=True, text=True,
                         env=ENV, cwd=cwd)
    assert out.returncode == 0, out.stderr
    return int(out.stdout.strip()), sorted(p.name for p in cwd.iterdir())


def test_warnings_are_routed_and_no_log_file_is_written(tmp_path):
    caught, files = _run("routed", tmp_path)
    assert caught == 1 and files == []


def test_without_the_handler_mujoco_writes_its_log(tmp_path):
    """The control: MuJoCo's default handler writes the file the routing avoids."""
    caught, files = _run("default", tmp_path)
    assert caught == 0 and files == ["MUJOCO_LOG.TXT"]


def test_compile_model_installs_the_handler():
    import mujoco

    from etpc.scenario import load_scenario
    from etpc.testbed.model import _mujoco_warning, compile_model
    mujoco.set_mju_user_warning(None)
    compile_model(load_scenario("experiment1")["testbed"], 0.01)
    assert mujoco.get_mju_user_warning() is _mujoco_warning
