"""`etpc testbed`: JSON shapes, output folder, variants, safety stops, video and snapshots."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from etpc.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _json(capsys, *argv):
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def test_experiment1_json_and_one_variant(tmp_path, capsys):
    out = _json(capsys, "testbed", "experiment1", "--set", "run.duration=5", "--json",
                "--out", str(tmp_path / "all"))
    assert out["scenario"] == "experiment1"
    assert set(out["runs"]) == {"delayfree", "nocomp", "proposed"}
    one = _json(capsys, "testbed", "experiment1", "--set", "run.duration=5", "--set",
                "controller.kind=proposed", "--json", "--out", str(tmp_path / "one"))
    for key in ("sc_rate", "ca_rate", "iae", "steady_state_error", "stable", "k_w", "steps",
                "paper_k_w", "delay_bound_violations", "stop_reason"):
        assert key in one
    assert one == out["runs"]["proposed"]
    assert one["sc_bounds"] == [1, 11] and one["ca_bounds"] == [1, 10]


def test_output_folder_named_on_screen(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["testbed", "experiment2", "--set", "run.duration=3"]) == 0
    text = capsys.readouterr().out
    folder = Path(text.split("outputs: ")[1].split()[0])
    assert folder.parent == Path("out") and folder.name.startswith("experiment2-")
    summary = json.loads((folder / "summary.json").read_text())
    assert list(summary["runs"]) == ["su=0.001,sy=1e-6", "su=0.01,sy=1e-5", "su=0.1,sy=1e-4"]
    assert "tracking" in summary["runs"]["su=0.1,sy=1e-4"]
    assert sorted(p.name for p in folder.glob("log-*.csv")) == [
        "log-su=0.001,sy=1e-6.csv", "log-su=0.01,sy=1e-5.csv", "log-su=0.1,sy=1e-4.csv"]
    assert "sc_rate" in text and not list(folder.glob("*.part"))


def test_variants_with_several_kinds_are_labelled(tmp_path, capsys):
    out = _json(capsys, "testbed", "experiment2", "--set", "run.duration=2", "--set",
                'controller.kind=["nocomp", "proposed"]', "--json", "--out", str(tmp_path))
    assert list(out["runs"])[:2] == ["su=0.001,sy=1e-6/nocomp", "su=0.001,sy=1e-6/proposed"]


@pytest.mark.parametrize("args, message", [
    (["--set", "testbed.physics_timestep=0.003"], "does not divide plant.Ts"),
    (["--set", "testbed.model=nowhere.xml"], "nowhere.xml: MuJoCo could not load it"),
    (["--set", "testbed.variants=[{label='a', trigger={sigma_u=-1}}]"],
     "testbed.variants[0] (a): trigger.sigma_u"),
    (["--set", "testbed.variants=[{label='a'}, {label='a'}]"], "testbed.variants"),
    (["--set", "testbed.yaw_mode=loose"], "testbed.yaw_mode"),
    (["--video", "/no/such/folder/v.mp4"], "--video: folder '/no/such/folder' does not exist"),
    (["--snapshot", "frame.jpg"], "--snapshot: expected a .png file"),
])
def test_bad_input_one_line_status_2(tmp_path, capsys, args, message):
    assert main(["testbed", "experiment1", "--out", str(tmp_path / "o"), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()             # refused before anything ran


def test_unstable_run_stops_with_when_and_why(tmp_path, capsys):
    # a load the saturated motors cannot hold (±10 V each: at most ±85 V of roll command)
    out = _json(capsys, "testbed", "experiment1", "--set", "controller.kind=proposed",
                "--set", "disturbance.steps=[[0.0, 0.0], [1.0, -200.0]]", "--json",
                "--out", str(tmp_path))
    assert out["stable"] is False
    assert "left the mechanical range ±37.5 deg" in out["stop_reason"]
    assert out["stop_reason"].startswith("t = ") and out["duration"] < 10


def _frames(path):
    import imageio_ffmpeg
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    frames = [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]
    return meta, frames


def test_video_done_when(tmp_path, capsys):
    """The issue's command: 20 s at 30 fps decodes to 600 frames that are not blank."""
    video, snap = tmp_path / "out.mp4", tmp_path / "last.png"
    plain = _json(capsys, "testbed", "experiment1", "--set", "controller.kind=proposed",
                  "--set", "run.duration=20", "--json", "--out", str(tmp_path / "a"))
    filmed = _json(capsys, "testbed", "experiment1", "--set", "controller.kind=proposed",
                   "--set", "run.duration=20", "--video", str(video), "--snapshot", str(snap),
                   "--json", "--out", str(tmp_path / "b"))
    assert filmed == plain                              # filming never changes the run
    meta, frames = _frames(video)
    assert meta["size"] == (640, 480) and meta["fps"] == 30
    assert abs(len(frames) - 600) <= 1
    for f in frames[::100]:
        assert f.std() > 10                             # not a blank (uniform) frame
    assert np.abs(frames[0].astype(int) - frames[300]).mean() > 0.5   # the scene moves
    assert snap.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.rglob("*.part*"))


def test_snapshot_per_variant_and_size(tmp_path, capsys):
    snap = tmp_path / "s.png"
    assert main(["testbed", "experiment2", "--set", "run.duration=0.5", "--set",
                 "testbed.video_width=320", "--set", "testbed.video_height=240",
                 "--snapshot", str(snap), "--out", str(tmp_path / "o")]) == 0
    pngs = sorted(p.name for p in tmp_path.glob("s-*.png"))
    assert len(pngs) == 3
    import imageio_ffmpeg
    meta = next(imageio_ffmpeg.read_frames(str(tmp_path / pngs[0])))
    assert meta["size"] == (320, 240)


def test_missing_renderer_names_library_and_package(tmp_path):
    """MUJOCO_GL=osmesa on a machine without libOSMesa: one line naming what to install."""
    env = dict(os.environ, MUJOCO_GL="osmesa", PYTHONPATH=str(ROOT))
    env.pop("PYOPENGL_PLATFORM", None)
    proc = subprocess.run([sys.executable, "-m", "etpc", "testbed", "experiment1", "--set",
                           "run.duration=0.1", "--snapshot", str(tmp_path / "x.png"), "--out",
                           str(tmp_path / "o")], env=env, capture_output=True, text=True,
                          timeout=120)
    if proc.returncode == 0:
        pytest.skip("this machine has OSMesa")
    assert proc.returncode == 2, proc.stderr
    assert "libOSMesa" in proc.stderr and "libosmesa6" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_interrupted_run_leaves_finished_outputs(tmp_path, capsys, monkeypatch):
    """Ctrl-C in the second run: the first run's files are complete, the second's hold the
    samples run so far (summary.json says how many), the videos are playable."""
    from etpc.testbed.plant import HoverPlant
    advance, calls = HoverPlant.advance, []

    def interrupting(self, u, w):
        calls.append(1)
        if len(calls) == 300 + 150:             # 3 s runs: halfway through the second
            raise KeyboardInterrupt
        advance(self, u, w)

    monkeypatch.setattr(HoverPlant, "advance", interrupting)
    video = tmp_path / "v.mp4"
    assert main(["testbed", "experiment1", "--set", "run.duration=3", "--video", str(video),
                 "--out", str(tmp_path / "o")]) == 130
    assert "interrupted" in capsys.readouterr().err
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert list(summary["runs"]) == ["delayfree", "nocomp"]
    assert summary["runs"]["delayfree"]["steps"] == 300
    assert 140 <= summary["runs"]["nocomp"]["steps"] <= 160
    assert (tmp_path / "o" / "log-delayfree.csv").exists()
    assert (tmp_path / "o" / "log-nocomp.csv").exists()
    assert len(_frames(tmp_path / "v-delayfree.mp4")[1]) == 90
    assert 40 <= len(_frames(tmp_path / "v-nocomp.mp4")[1]) <= 50
    assert not list(tmp_path.rglob("*.part*"))


def test_cli_and_schema_stay_light():
    """Building the parser and loading a test-bed scenario import neither MuJoCo nor OpenGL."""
    code = ("import sys; from etpc.cli import build_parser; build_parser(); "
            "from etpc.scenario import load_scenario; load_scenario('experiment2'); "
            "print(sorted(m for m in ('mujoco', 'OpenGL', 'imageio_ffmpeg', 'scipy') "
            "if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=str(ROOT)),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_run_options_per_variant(tmp_path, capsys):
    """--mcap writes one file per variant with the test-bed topics; --plot draws every run."""
    from etpc.io.recording import read_recording
    mcap, plot = tmp_path / "r.mcap", tmp_path / "p.png"
    out = _json(capsys, "testbed", "experiment2", "--set", "run.duration=1", "--mcap", str(mcap),
                "--plot", str(plot), "--quiet", "--json", "--out", str(tmp_path / "o"))
    for label, summary in out["runs"].items():
        rec = read_recording(tmp_path / f"r-{label}.mcap")
        motors = rec.messages["/testbed/motors"]
        assert len(motors) == 100 and len(motors[0]["voltages"]) == 4
        assert len(rec.messages["/testbed/joints"][0]["positions"]) == 3
        assert rec.summary["ca_transmissions"] == summary["ca_transmissions"]
    assert plot.read_bytes()[:4] == b"\x89PNG"


HEADLESS = """
import os, sys
from etpc.cli import main
out = sys.argv[1]
assert main(["testbed", "experiment1", "--set", "run.duration=0.2", "--set",
             "controller.kind=proposed", "--json", "--out", out + "/a"]) == 0
print("gl", "glfw" in sys.modules, "OpenGL" in sys.modules, "MUJOCO_GL" in os.environ)
assert main(["testbed", "experiment1", "--set", "run.duration=0.2", "--set",
             "controller.kind=proposed", "--json", "--out", out + "/b", "--set",
             "testbed.video_width=64", "--set", "testbed.video_height=48",
             "--snapshot", out + "/s.png"]) == 0
"""


def test_run_without_rendering_loads_no_opengl(tmp_path):
    """With MUJOCO_GL unset, a run that renders nothing imports MuJoCo without GLFW or
    PyOpenGL and leaves MUJOCO_GL unset: a snapshot afterwards in the same process works."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for name in ("MUJOCO_GL", "PYOPENGL_PLATFORM"):
        env.pop(name, None)
    proc = subprocess.run([sys.executable, "-c", HEADLESS, str(tmp_path)], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "gl False False False" in proc.stdout
    assert (tmp_path / "s.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
