"""Offscreen rendering of the test-bed: OpenGL context, frames, video and snapshots.

No display and no GPU are needed: the context is EGL (Mesa's software renderer when there is
no GPU) and falls back to OSMesa; ``MUJOCO_GL=egl`` or ``osmesa`` forces one, any other value
is refused. When neither works the error names the missing library and the Debian/Ubuntu
package that provides it. Shadows and reflections are off: on a CPU they cost more than the
rest of the frame; the sky is a gradient skybox and the lights of ``models/scene.xml`` shade
the shapes.

A frame shows the Hover from the ``testbed.video_camera`` camera (``front``: fixed on the roll
axis; ``tracking``: turns with yaw), the translucent set-point ghost (``testbed.ghost``), a text
overlay and, unless ``testbed.video_inset = false``, a strip chart of roll against set-point over
the last :data:`INSET_SECONDS` s drawn by MuJoCo's own figure renderer.

Frames go to ffmpeg (the binary shipped in the ``imageio-ffmpeg`` wheel) as they are rendered,
never all in memory; the MP4's index (``moov``) is moved before the data (``-movflags
+faststart``) so a browser starts playing before the download ends. Files are written under a
temporary name and renamed when complete, so an interrupted run leaves a playable video of what
was rendered.
"""

from __future__ import annotations

import importlib
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from etpc.io.outputs import AtomicFile

from .model import TestbedError

__all__ = ["gl_backend", "OffscreenRenderer", "StripChart", "VideoRecorder",
           "SnapshotRecorder", "frame_writer", "BACKEND_LIBRARIES", "INSET_SECONDS",
           "HOVER_BODIES"]

INSET_SECONDS = 10.0
# the bodies of the apparatus itself (not the floor, not the ghost)
HOVER_BODIES = ("base", "yaw_link", "pitch_link", "frame")

# backend -> (library it loads, package that provides it)
BACKEND_LIBRARIES = {"egl": ("libEGL.so.1 (with Mesa's libEGL_mesa.so.0)",
                             "libegl1 and libegl-mesa0 (apt)"),
                     "osmesa": ("libOSMesa.so", "libosmesa6 (apt)")}

_PROBE = ("from mujoco.{0} import GLContext; c = GLContext(16, 16); c.make_current(); "
          "import mujoco, numpy; m = mujoco.MjModel.from_xml_string('<mujoco/>'); "
          "mujoco.MjrContext(m, 100); c.free()")


def _works_in_subprocess(backend):
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE.format(backend)], env=env,
                              capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return str(exc)
    return None if proc.returncode == 0 else (proc.stderr.strip().splitlines() or ["?"])[-1]


_CHOSEN = []


def gl_backend():
    """Choose the OpenGL backend of this process: ``"egl"`` or ``"osmesa"``.

    PyOpenGL binds one platform per process, so the choice is made before it is imported:
    EGL is tried first and OSMesa after it, each in a short subprocess; ``MUJOCO_GL=osmesa``
    asks for OSMesa only. Once PyOpenGL is imported (e.g. ``import mujoco`` with
    ``MUJOCO_GL=egl``) its platform is the only candidate. The choice is exported as
    ``MUJOCO_GL``/``PYOPENGL_PLATFORM``; call this before importing mujoco to get the fallback.

    Raises
    ------
    TestbedError
        ``MUJOCO_GL`` names another platform (glx needs a display), or no backend works; the
        message names the libraries and packages to install.
    """
    forced = os.environ.get("MUJOCO_GL", "").lower()
    if forced not in ("", *BACKEND_LIBRARIES):
        # glx needs a display, and MuJoCo would silently fall back to another platform
        raise TestbedError(f"MUJOCO_GL: offscreen rendering takes egl or osmesa (or unset: "
                           f"egl, then osmesa), got {os.environ['MUJOCO_GL']!r}")
    if _CHOSEN:
        return _CHOSEN[0]
    bound = os.environ.get("PYOPENGL_PLATFORM", "").lower() if "OpenGL" in sys.modules else None
    if bound is not None:
        if bound not in BACKEND_LIBRARIES:
            raise TestbedError(f"offscreen rendering unavailable: OpenGL is already bound to "
                               f"{bound or 'the default (GLX)'} platform; run with "
                               f"MUJOCO_GL=egl or MUJOCO_GL=osmesa")
        _CHOSEN.append(bound)
        return bound
    errors = []
    for backend in (["osmesa"] if forced == "osmesa" else ["egl", "osmesa"]):
        err = _works_in_subprocess(backend)
        if err is None:
            os.environ["MUJOCO_GL"] = os.environ["PYOPENGL_PLATFORM"] = backend
            _CHOSEN.append(backend)
            return backend
        errors.append(_missing(backend, err))
    raise TestbedError("offscreen rendering unavailable: " + "; ".join(errors))


def _missing(backend, err):
    lib, pkg = BACKEND_LIBRARIES.get(backend, (backend, "?"))
    return f"{backend} failed ({err}): needs {lib}, provided by {pkg}"


def _context(backend, width, height):
    try:
        module = importlib.import_module(f"mujoco.{backend}")
        ctx = module.GLContext(width, height)
        ctx.make_current()
    except Exception as exc:  # any failure here means "this backend is missing"
        raise TestbedError("offscreen rendering unavailable: "
                           + _missing(backend, f"{type(exc).__name__}: {exc}")) from None
    return ctx


class OffscreenRenderer:
    """RGB frames of a model's camera, with a two-line text overlay and an optional inset.

    Parameters
    ----------
    model : mujoco.MjModel
    width, height : int
        Frame size, px.
    camera : str
        Name of a camera of the model (``models/scene.xml``: ``front`` and ``tracking``).

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> from etpc.testbed.experiments import make_plant
    >>> plant = make_plant(load_scenario("experiment1"))
    >>> r = OffscreenRenderer(plant.scene_model, 64, 48)
    >>> r.render(plant.scene_data(), "t = 0.00 s", "proposed").shape
    (48, 64, 3)
    >>> r.close()
    """

    def __init__(self, model, width: int, height: int, camera: str = "front"):
        import mujoco
        self._mj = mujoco
        self.model = model
        self.width, self.height = int(width), int(height)
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam_id < 0:
            raise TestbedError(f"testbed.video_camera: the model has no camera named "
                               f"{camera!r} to render from")
        self.backend = gl_backend()
        self._gl = _context(self.backend, self.width, self.height)
        try:
            self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        except mujoco.FatalError as exc:
            self._gl.free()
            raise TestbedError(f"testbed.video_width, testbed.video_height: {self.width} x "
                               f"{self.height} px cannot be rendered offscreen ({exc})") from None
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        self._scene = mujoco.MjvScene(model, maxgeom=300)
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
            self._scene.flags[flag] = 0
        self._opt = mujoco.MjvOption()
        self._pert = mujoco.MjvPerturb()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = cam_id
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.zeros((self.height, self.width, 3), dtype=np.uint8)

    def _update(self, data):
        mj = self._mj
        # positions only: mj_forward would also refresh the solver's warm start and could
        # change the run by round-off; recording must never change results
        mj.mj_kinematics(self.model, data)
        mj.mj_camlight(self.model, data)
        self._gl.make_current()
        mj.mjv_updateScene(self.model, data, self._opt, self._pert, self._cam,
                           mj.mjtCatBit.mjCAT_ALL, self._scene)

    def render(self, data, top_left: str = "", top_right: str = "", inset=None) -> np.ndarray:
        """One frame of ``data`` (kinematics refreshed here, the state is untouched).

        ``inset``: a :class:`StripChart` drawn in the bottom-left corner.
        """
        mj = self._mj
        self._update(data)
        mj.mjr_render(self._rect, self._scene, self._ctx)
        if top_left or top_right:
            mj.mjr_overlay(mj.mjtFont.mjFONT_NORMAL, mj.mjtGridPos.mjGRID_TOPLEFT, self._rect,
                           top_left, top_right, self._ctx)
        if inset is not None:
            inset.draw(self._ctx, self.width, self.height)
        mj.mjr_readPixels(self._rgb, None, self._rect, self._ctx)
        return self._rgb[::-1]

    def body_mask(self, data, bodies=HOVER_BODIES) -> np.ndarray:
        """Boolean (height, width) image: the pixels where a geom of ``bodies`` is drawn.

        Rendered with MuJoCo's segmentation (each geom in its own flat colour), so it tells
        what the camera frames; used to check that the Hover fills the frame.
        """
        mj = self._mj
        ids = {self.model.body(name).id for name in bodies}
        self._update(data)
        flags = (mj.mjtRndFlag.mjRND_SEGMENT, mj.mjtRndFlag.mjRND_IDCOLOR)
        for flag in flags:
            self._scene.flags[flag] = 1
        try:
            mj.mjr_render(self._rect, self._scene, self._ctx)
            seg = np.zeros((self.height, self.width, 3), dtype=np.uint8)
            mj.mjr_readPixels(seg, None, self._rect, self._ctx)
        finally:
            for flag in flags:
                self._scene.flags[flag] = 0
        # IDCOLOR: colour = segid + 1, segid indexes the scene's geoms
        segid = (seg[::-1, :, 0].astype(np.int64) + (seg[::-1, :, 1].astype(np.int64) << 8)
                 + (seg[::-1, :, 2].astype(np.int64) << 16)) - 1
        wanted = np.zeros(max(self._scene.ngeom, 1) + 1, dtype=bool)
        for i in range(self._scene.ngeom):
            g = self._scene.geoms[i]
            if g.objtype == mj.mjtObj.mjOBJ_GEOM and self.model.geom_bodyid[g.objid] in ids:
                wanted[i] = True
        return wanted[np.clip(segid, -1, self._scene.ngeom)]

    def close(self):
        if self._ctx is not None:
            self._ctx.free()
            self._gl.free()
            self._ctx = None


class StripChart:
    """Roll and set-point over the last ``seconds``, for :meth:`OffscreenRenderer.render`.

    Drawn with ``mujoco.mjr_figure`` in a panel in the bottom-left corner (0.42 of the
    frame's width, 0.36 of its height); values in degrees, time on the x axis in s.
    """

    def __init__(self, seconds: float = INSET_SECONDS):
        import mujoco
        self._mj = mujoco
        self.seconds = float(seconds)
        fig = self.figure = mujoco.MjvFigure()
        fig.flg_extend = 0
        fig.gridsize = [3, 3]
        fig.xformat, fig.yformat = "%.0f", "%.0f"
        fig.figurergba = [1.0, 1.0, 1.0, 0.55]
        fig.panergba = [1.0, 1.0, 1.0, 0.65]
        fig.textrgb = [0.1, 0.1, 0.1]
        fig.gridrgb = [0.6, 0.6, 0.6]
        fig.linergb[0] = [0.0, 0.45, 0.7]          # roll: blue (Okabe-Ito)
        fig.linergb[1] = [0.1, 0.1, 0.1]           # set-point: black
        fig.linename[0] = "roll"
        fig.linename[1] = "set-point"
        fig.linewidth = 2.0
        fig.flg_legend = 1
        fig.legendrgba = [1.0, 1.0, 1.0, 0.0]      # no box over the lines
        # no title or axis label: at a video's size the font would leave no room for the plot
        # (the text overlay says the unit)
        self._t, self._y, self._r = [], [], []

    def add(self, t: float, roll: float, set_point: float):
        """Append a sample (s, rad, rad) and drop those older than the window."""
        self._t.append(t)
        self._y.append(math.degrees(roll))
        self._r.append(math.degrees(set_point))
        while self._t and self._t[0] < t - self.seconds:
            del self._t[0], self._y[0], self._r[0]

    def draw(self, ctx, width: int, height: int):
        mj, fig = self._mj, self.figure
        n = min(len(self._t), mj.mjMAXLINEPNT)
        if n == 0:
            return
        t = np.asarray(self._t[-n:])
        lo = min(min(self._y[-n:]), min(self._r[-n:]))
        hi = max(max(self._y[-n:]), max(self._r[-n:]))
        pad = max(0.5, 0.15 * (hi - lo))
        for line, values in ((0, self._y), (1, self._r)):
            fig.linepnt[line] = n
            data = fig.linedata[line]
            data[0:2 * n:2] = t
            data[1:2 * n:2] = values[-n:]
        fig.range[0] = [max(0.0, t[-1] - self.seconds), max(t[-1], self.seconds)]
        fig.range[1] = [math.floor(lo - pad), math.ceil(hi + pad)]
        w, h = min(width, max(int(0.42 * width), 160)), min(height, max(int(0.36 * height), 100))
        mj.mjr_figure(mj.MjrRect(0, 0, w, h), fig, ctx)


def frame_writer(path, width, height, fps=30.0, still=False):
    """A started imageio-ffmpeg writer: ``send(frame.tobytes())``, then ``close()``.

    ``still``: a single PNG image instead of an H.264 video.
    """
    import imageio_ffmpeg
    if still:
        kwargs = dict(fps=1, codec="png", pix_fmt_out="rgb24",
                      output_params=["-frames:v", "1", "-update", "1"])
    else:
        # veryfast: the encoder runs beside a software renderer on the same cores;
        # faststart: the index first, so a browser plays before the download completes
        kwargs = dict(fps=fps, codec="libx264", pix_fmt_out="yuv420p", quality=7,
                      output_params=["-preset", "veryfast", "-movflags", "+faststart"])
    writer = imageio_ffmpeg.write_frames(str(path), (width, height), macro_block_size=1,
                                         ffmpeg_log_level="error", **kwargs)
    writer.send(None)
    return writer


class _Recorder:
    """Shared part of the closed-loop observers below (``on_sample``, ``on_close``)."""

    def __init__(self, plant, path, tb, label):
        self.plant = plant
        self.path = Path(path)
        self.label = label
        self.ghost = tb["ghost"]
        model = plant.scene_model      # the physics model has no geoms, cameras or ghost
        self.renderer = OffscreenRenderer(model, tb["video_width"], tb["video_height"],
                                          tb.get("video_camera", "front"))
        self.inset = StripChart() if tb.get("video_inset", True) else None
        self.part = AtomicFile(path, keep_suffix=True)  # ffmpeg picks the format from it
        self.tmp = self.part.tmp
        self._mocap = int(model.body("setpoint").mocapid[0]) if self.ghost else -1
        self._parent = model.body("pitch_link").id

    def _pose_ghost(self, data, r):
        """Turn the ghost of ``data`` (:meth:`HoverPlant.scene_data`) to set-point ``r``."""
        if self._mocap >= 0:
            # ghost = the frame's parent orientation, turned to the set-point about -x
            half = 0.5 * float(r)
            self.renderer._mj.mju_mulQuat(data.mocap_quat[self._mocap],
                                          data.xquat[self._parent],
                                          np.array([math.cos(half), -math.sin(half), 0, 0]))

    def _frame(self, t, r, y_s):
        data = self.plant.scene_data()
        self._pose_ghost(data, r)
        return self.renderer.render(
            data, f"{self.label}\nt = {t:6.2f} s",
            f"set-point {math.degrees(r):+.1f} deg\nroll {math.degrees(y_s):+.2f} deg",
            self.inset)


class VideoRecorder(_Recorder):
    """Closed-loop observer that films a run at ``tb["video_fps"]`` into ``path`` (.mp4).

    Frame n shows the first sample at or after n / fps, so a 20 s run at 30 fps has 600.
    The inset's strip chart gets every sample, not only the filmed ones.
    """

    def __init__(self, plant, path, tb, label, Ts):
        super().__init__(plant, path, tb, label)
        self.Ts, self.fps = Ts, tb["video_fps"]
        self.frames = 0
        try:
            self.writer = frame_writer(self.tmp, self.renderer.width, self.renderer.height,
                                       self.fps)
        except BaseException:
            self.part.discard()
            self.renderer.close()
            raise

    def on_sample(self, k, log):
        t = k * self.Ts
        r, y_s = log["r"][k, 0], log["y_s"][k, 0]
        if self.inset is not None:
            self.inset.add(t, y_s, r)
        if t + 1e-9 < self.frames / self.fps:
            return
        self.writer.send(self._frame(t, r, y_s).tobytes())
        self.frames += 1

    def on_close(self, result):
        self.writer.close()
        self.renderer.close()
        self.part.commit()


class SnapshotRecorder(_Recorder):
    """Closed-loop observer that writes the state at the end of a run as a PNG into ``path``."""

    def __init__(self, plant, path, tb, label, Ts):
        super().__init__(plant, path, tb, label)
        self.Ts = Ts

    def on_sample(self, k, log):
        if self.inset is not None:
            self.inset.add(k * self.Ts, log["y_s"][k, 0], log["r"][k, 0])

    def on_close(self, result):
        try:
            log = result.log
            if len(log["k"]):
                frame = self._frame(len(log["k"]) * self.Ts, log["r"][-1, 0],
                                    self.plant.output()[1][0])
                writer = frame_writer(self.tmp, self.renderer.width, self.renderer.height,
                                      still=True)
                writer.send(frame.tobytes())
                writer.close()
                self.part.commit()
        finally:
            self.part.discard()
            self.renderer.close()
