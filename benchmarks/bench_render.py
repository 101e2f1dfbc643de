"""Offscreen rendering speed of the test-bed scene at 640x480, as the videos draw it.

Goal: >= 100 frames/s in software (EGL on Mesa's llvmpipe, or OSMesa): sky, lit lab floor,
propeller shields, translucent ghost, text overlay and the inset strip chart (shadows and
reflections off). Prints frames/s of rendering alone (scene update, render, overlay, inset,
read-back), without the inset, and with the H.264 encoder attached, each the best of
``repeats`` passes (shared machine).
Run: ``python benchmarks/bench_render.py``.
"""

from __future__ import annotations

import math
import os
import tempfile
import time

from etpc.testbed.render import gl_backend


def measure(frames=120, repeats=3, width=640, height=480):
    """Return the figures as a dict (name -> number)."""
    backend = gl_backend()
    from etpc.scenario import load_scenario
    from etpc.testbed.experiments import make_plant
    from etpc.testbed.render import OffscreenRenderer, StripChart, frame_writer
    plant = make_plant(load_scenario("experiment1"))
    renderer = OffscreenRenderer(plant.scene_model, width, height)
    roll = plant._roll_q
    inset = StripChart()
    for k in range(1000):                                      # a full 10 s window
        inset.add(k * 0.01, 0.05 * math.sin(k / 50), 0.087)

    def render_pass(sink=None, chart=inset):
        start = time.perf_counter()
        for i in range(frames):
            plant.data.qpos[roll] = 0.1 * math.sin(i / 10)    # a moving frame
            frame = renderer.render(plant.scene_data(), f"t = {i / 30:.2f} s", "bench", chart)
            if sink is not None:
                sink.send(frame.tobytes())
        return frames / (time.perf_counter() - start)

    render_pass()                                              # warm-up
    fps = max(render_pass() for _ in range(repeats))
    bare = max(render_pass(chart=None) for _ in range(repeats))
    with tempfile.TemporaryDirectory() as tmp:
        best = 0.0
        for _ in range(repeats):
            writer = frame_writer(os.path.join(tmp, "bench.mp4"), width, height, 30)
            best = max(best, render_pass(writer))
            writer.close()
    renderer.close()
    return {f"render_fps_{width}x{height}": fps,
            f"render_fps_{width}x{height}_no_inset": bare,
            f"render_encode_fps_{width}x{height}": best,
            "render_backend_is_egl": float(backend == "egl")}


if __name__ == "__main__":
    for name, value in measure().items():
        print(f"{name:32s} {value:10.1f}")
