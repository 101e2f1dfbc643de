"""Offscreen rendering speed of the test-bed scene at 640x480 (issue: see what happened).

Goal: >= 100 frames/s in software (EGL on Mesa's llvmpipe, or OSMesa), with shadows and
reflections off. Prints frames/s of rendering alone (scene update, render, overlay, read-back)
and with the H.264 encoder attached, each the best of ``repeats`` passes (shared machine).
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
    from etpc.testbed.render import OffscreenRenderer, frame_writer
    plant = make_plant(load_scenario("experiment1"))
    renderer = OffscreenRenderer(plant.model, width, height)
    roll = plant._roll_q

    def render_pass(sink=None):
        start = time.perf_counter()
        for i in range(frames):
            plant.data.qpos[roll] = 0.1 * math.sin(i / 10)    # a moving frame
            frame = renderer.render(plant.data, f"t = {i / 30:.2f} s", "bench")
            if sink is not None:
                sink.send(frame.tobytes())
        return frames / (time.perf_counter() - start)

    render_pass()                                              # warm-up
    fps = max(render_pass() for _ in range(repeats))
    with tempfile.TemporaryDirectory() as tmp:
        best = 0.0
        for _ in range(repeats):
            writer = frame_writer(os.path.join(tmp, "bench.mp4"), width, height, 30)
            best = max(best, render_pass(writer))
            writer.close()
    renderer.close()
    return {f"render_fps_{width}x{height}": fps, f"render_encode_fps_{width}x{height}": best,
            "render_backend_is_egl": float(backend == "egl")}


if __name__ == "__main__":
    for name, value in measure().items():
        print(f"{name:32s} {value:10.1f}")
