"""SIGTERM finalises every file like Ctrl-C; after SIGKILL, ``etpc recover`` salvages the MCAP.

Real subprocesses receive real signals; the files are read back with ``mcap``'s own reader.
"""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def _start(tmp_path, *extra):
    return subprocess.Popen(
        [sys.executable, "-m", "etpc", "simulate", "example2", "--set", "run.duration=2000",
         "--set", "controller.kind=proposed", "--quiet", "--mcap", str(tmp_path / "r.mcap"),
         *extra], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_part(tmp_path, proc, min_bytes=0):
    """Until the recording's temporary file exists (and holds ``min_bytes``)."""
    deadline = time.monotonic() + 60
    while proc.poll() is None and time.monotonic() < deadline:
        parts = list(tmp_path.glob("r.mcap.*.part"))
        if parts and parts[0].stat().st_size >= min_bytes:
            return parts[0]
        time.sleep(0.05)
    raise AssertionError("the recording never started")


def _messages(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        topics = [channel.topic for _, channel, _ in reader.iter_messages()]
    return meta, topics


def test_sigterm_finalises_mcap_and_log(tmp_path):
    proc = _start(tmp_path, "--log", str(tmp_path / "r.csv"))
    _wait_for_part(tmp_path, proc)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "terminated" in err and "Traceback" not in err
    meta, topics = _messages(tmp_path / "r.mcap")
    assert "/run/summary" in topics and topics.count("/plant/output") > 0
    with open(tmp_path / "r.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert len(rows) - 1 == topics.count("/plant/output")   # the same samples in both
    with open(tmp_path / "r.mcap", "rb") as fh:
        summary = [json.loads(msg.data) for _, channel, msg in make_reader(fh).iter_messages()
                   if channel.topic == "/run/summary"]
    assert summary[0]["interrupted"] and summary[0]["steps"] == len(rows) - 1  # and the summary
    assert not list(tmp_path.glob("*.part"))


def test_sigkill_then_recover_gives_a_readable_file(tmp_path):
    proc = _start(tmp_path)
    part = _wait_for_part(tmp_path, proc, min_bytes=300_000)  # a few chunks on disk
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    with open(part, "rb") as fh:                          # what the issue saw: unreadable
        try:
            list(make_reader(fh).iter_messages())
            readable = True
        except Exception:
            readable = False
    assert not readable
    out = subprocess.run([sys.executable, "-m", "etpc", "recover", str(part)], env=ENV,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    meta, topics = _messages(tmp_path / "r.mcap")
    assert meta["recovery"]["interrupted"] == "true"
    assert int(meta["recovery"]["messages"]) == len(topics) > 1000
    assert meta["scenario"]["name"] == "example2"
    assert f"recovered {len(topics)} messages" in out.stdout
