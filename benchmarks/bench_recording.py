"""Cost of recording a run, per sample: which MCAP writer, and what the Foxglove topics add.

Budget: the Foxglove-native content (``/tf`` per sample, ``/scene`` once) must cost <= 10 µs
per sample. Two ways of writing it are measured side by side, on the same synthetic samples
(the test-bed's signals, 4 frames per ``/tf``):

* ``sdk``: the Foxglove SDK's MCAP writer, ``/tf`` as the SDK's ``FrameTransforms`` (protobuf,
  the well-known schema) -- what :class:`etpc.io.recording.McapRecorder` does;
* ``mcap``: the ``mcap`` package's writer, ``/tf`` as JSON ``foxglove.FrameTransforms``.

For each, the numeric topics alone (7 per-sample JSON topics and the 2 test-bed ones) and with
``/tf``; "tf marginal" is the difference. CPU time (process time) per sample, best of
``repeats``; zstd chunks in both. Then the whole recorder on a real ``etpc simulate`` run:
overhead per sample against the same run without it, and bytes per sample.

Run ``PYTHONPATH=. python benchmarks/bench_recording.py``; ``measure()`` returns the figures
(name -> number) for ``benchmarks/run_all.py``.
"""

from __future__ import annotations

import io
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

N = 20_000
_TOPICS = ("/reference", "/plant/output", "/sensor/measurement", "/controller/estimate",
           "/controller/command", "/actuator/applied", "/disturbance", "/testbed/motors",
           "/testbed/joints")
_encode = json.JSONEncoder(separators=(",", ":")).encode


def _numeric(k, t):
    """The per-sample JSON messages of the recorder (same shapes, synthetic numbers)."""
    x = 0.01 * math.sin(t)
    return ({"k": k, "t": t, "r": [0.087]}, {"k": k, "t": t, "y_s": [x], "x": [x, 0.1]},
            {"k": k, "t": t, "y": [x], "sent": k % 3 == 0},
            {"k": k, "t": t, "z_hat": [x, 0.1], "chi_hat": [0.2], "omega_hat": [0.2],
             "d_sc": 3},
            {"k": k, "t": t, "u_tilde": [0.5], "u": [0.5], "fired": k % 4 == 0},
            {"k": k, "t": t, "u": [0.5], "d_ca": 2}, {"k": k, "t": t, "w": [0.0]},
            {"k": k, "t": t, "voltages": [2.0, 2.0, 2.1, 1.9]},
            {"k": k, "t": t, "positions": [0.0, 0.0, x]})


def _frames():
    from etpc.io.scene3d import Frame
    return [Frame("yaw", "base", (0, 0, 0.4), axis=(0, 0, 1), source=("joints", 0)),
            Frame("pitch", "yaw", (0, 0, 0), axis=(0, -1, 0), source=("joints", 1)),
            Frame("roll", "pitch", (0, 0, 0), axis=(-1, 0, 0), source=("joints", 2)),
            Frame("setpoint", "pitch", (0, 0, 0), axis=(-1, 0, 0), source=("r", 0))]


def _sdk(with_tf):
    import foxglove
    from foxglove.channels import FrameTransformsChannel

    from etpc.io.scene3d import TransformBuilder
    ctx = foxglove.Context()
    writer = foxglove.open_mcap(io.BytesIO(), context=ctx)
    chans = [foxglove.Channel(t, schema={"type": "object"}, message_encoding="json",
                              context=ctx) for t in _TOPICS]
    tf, builder = FrameTransformsChannel("/tf", context=ctx), TransformBuilder(_frames())
    log = {"r": np.full((N, 1), 0.087)}
    start = time.process_time()
    for k in range(N):
        ns = k * 10_000_000
        msgs = _numeric(k, k * 0.01)
        for ch, msg in zip(chans, msgs):
            ch.log(_encode(msg).encode(), log_time=ns)
        if with_tf:
            tf.log(builder.message(ns, {"joints": msgs[-1]["positions"]}, log, k), log_time=ns)
    writer.close()
    return 1e6 * (time.process_time() - start) / N


def _tf_json(ns, joints, r):
    out = []
    for f in _frames():
        angle = joints[f.source[1]] if f.source[0] == "joints" else r
        s = math.sin(0.5 * angle)
        out.append({"timestamp": {"sec": ns // 10**9, "nsec": ns % 10**9},
                    "parent_frame_id": f.parent, "child_frame_id": f.child,
                    "translation": {"x": f.translation[0], "y": f.translation[1],
                                    "z": f.translation[2]},
                    "rotation": {"x": f.axis[0] * s, "y": f.axis[1] * s, "z": f.axis[2] * s,
                                 "w": math.cos(0.5 * angle)}})
    return {"transforms": out}


def _mcap(with_tf):
    from mcap.writer import CompressionType, Writer
    writer = Writer(io.BytesIO(), compression=CompressionType.ZSTD)
    writer.start()
    sid = writer.register_schema("etpc", "jsonschema", b'{"type":"object"}')
    chans = [writer.register_channel(t, "json", sid) for t in _TOPICS]
    tf_sid = writer.register_schema("foxglove.FrameTransforms", "jsonschema",
                                    b'{"type":"object"}')
    tf = writer.register_channel("/tf", "json", tf_sid)
    start = time.process_time()
    for k in range(N):
        ns = k * 10_000_000
        msgs = _numeric(k, k * 0.01)
        for ch, msg in zip(chans, msgs):
            writer.add_message(ch, log_time=ns, publish_time=ns, sequence=k,
                               data=_encode(msg).encode())
        if with_tf:
            writer.add_message(tf, log_time=ns, publish_time=ns, sequence=k, data=_encode(
                _tf_json(ns, msgs[-1]["positions"], 0.087)).encode())
    writer.finish()
    return 1e6 * (time.process_time() - start) / N


def _best(fn, repeats):
    return min(fn() for _ in range(repeats))


def _recorder_overhead():
    from etpc.io.recording import McapRecorder
    from etpc.runner import simulate_scenario
    from etpc.scenario import load_scenario
    scn = load_scenario("example2", [("controller.kind", "proposed")])
    steps = int(round(scn["run"]["duration"] / scn["plant"]["Ts"]))

    def cpu(fn):
        start = time.process_time()
        fn()
        return time.process_time() - start

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        plain = min(cpu(lambda: simulate_scenario(scn, "proposed")) for _ in range(3))
        recorded = min(cpu(lambda: simulate_scenario(
            scn, "proposed", [McapRecorder(path, scn, "proposed")])) for _ in range(3))
        size = path.stat().st_size
    return 1e6 * (recorded - plain) / steps, size / steps


def measure(repeats=3):
    """Return the figures as a dict (name -> number)."""
    out = {}
    for name, fn in (("sdk", _sdk), ("mcap", _mcap)):
        numeric = _best(lambda fn=fn: fn(False), repeats)
        full = _best(lambda fn=fn: fn(True), repeats)
        out[f"{name}_numeric_us_per_sample"] = numeric
        out[f"{name}_with_tf_us_per_sample"] = full
        out[f"{name}_tf_marginal_us_per_sample"] = full - numeric
    overhead, size = _recorder_overhead()
    out["recorder_overhead_us_per_sample"] = overhead
    out["mcap_bytes_per_sample"] = size
    return out


if __name__ == "__main__":
    for name, value in measure().items():
        print(f"{name:36s} {value:10.2f}")
