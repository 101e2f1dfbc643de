"""Videos of the test-bed: what a viewer sees, and that a browser can stream the file.

The MP4's atom order is read by ffmpeg's own MP4 demuxer (its trace log), not by our code;
how much of the picture the Hover fills is measured on MuJoCo's segmentation rendering of the
video's camera at t = 10 s.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")
ROOT = Path(__file__).resolve().parents[1]


def _atoms(path):
    """Top-level MP4 atoms in file order, as ffmpeg's demuxer reports them."""
    import imageio_ffmpeg
    proc = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-v", "trace",
                           "-i", str(path), "-f", "null", "-"], capture_output=True, text=True,
                          timeout=120)
    return re.findall(r"type:'(\w+)' parent:'root'", proc.stderr)


class _MaskAt:
    """Observer: the video recorder's camera segmentation of the Hover at time ``t``."""

    def __init__(self, recorder, Ts, t):
        self.recorder, self.k, self.mask = recorder, round(t / Ts), None

    def on_sample(self, k, log):
        if k == self.k:
            data = self.recorder.plant.scene_data()
            self.recorder._pose_ghost(data, log["r"][k, 0])
            self.mask = self.recorder.renderer.body_mask(data)

    def on_close(self, result):
        pass


@pytest.mark.parametrize("camera", ["front", "tracking"])
def test_video_streams_and_the_hover_fills_the_frame(tmp_path, camera):
    from etpc.scenario import load_scenario
    from etpc.testbed.experiments import run_experiment
    from etpc.testbed.render import VideoRecorder
    scn = load_scenario("experiment1", [("controller.kind", "proposed"),
                                        ("run.duration", "10.2"),
                                        ("testbed.video_camera", camera)])
    probes = []

    def observers_for(vscn, label, plant):
        video = VideoRecorder(plant, tmp_path / "v.mp4", vscn["testbed"], label,
                              vscn["plant"]["Ts"])
        probes.append(_MaskAt(video, vscn["plant"]["Ts"], 10.0))
        return [video, probes[-1]]

    run_experiment(scn, observers_for)
    atoms = _atoms(tmp_path / "v.mp4")
    assert "moov" in atoms and "mdat" in atoms
    assert atoms.index("moov") < atoms.index("mdat")          # faststart: index first
    mask = probes[0].mask
    rows = np.flatnonzero(mask.any(axis=1))
    assert mask.shape == (480, 640)
    assert (rows[-1] - rows[0] + 1) >= 0.5 * mask.shape[0]


def test_inset_chart_and_ghost_change_the_picture(tmp_path):
    from etpc.scenario import load_scenario
    from etpc.testbed.experiments import make_plant
    from etpc.testbed.render import _Recorder
    scn = load_scenario("experiment1")
    frames = {}
    for inset in (True, False):
        plant = make_plant(scn)
        rec = _Recorder(plant, tmp_path / "x.png", dict(scn["testbed"], video_inset=inset),
                        "proposed")
        for k in range(200):
            rec.inset and rec.inset.add(k * 0.01, 0.05 * np.sin(k / 20), 0.087)
        frames[inset] = rec._frame(2.0, 0.087, 0.0).astype(int)
        rec.renderer.close()
    h, w, _ = frames[True].shape
    corner = (slice(int(0.7 * h), h), slice(0, int(0.4 * w)))
    assert np.abs(frames[True][corner] - frames[False][corner]).mean() > 5   # the chart is there
    top = (slice(0, int(0.5 * h)), slice(0, w))
    assert np.abs(frames[True][top] - frames[False][top]).mean() < 1         # and only there


@pytest.mark.parametrize("value", ["glx", "nonsense"])
def test_other_mujoco_gl_values_are_refused(tmp_path, value):
    env = dict(os.environ, MUJOCO_GL=value, PYTHONPATH=str(ROOT))
    env.pop("PYOPENGL_PLATFORM", None)
    proc = subprocess.run([sys.executable, "-m", "etpc", "testbed", "experiment1", "--set",
                           "run.duration=0.1", "--video", str(tmp_path / "v.mp4"), "--out",
                           str(tmp_path / "o")], env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "MUJOCO_GL" in proc.stderr
    assert value in proc.stderr and "egl or osmesa" in proc.stderr
    assert not (tmp_path / "o").exists() and not list(tmp_path.glob("v*"))
