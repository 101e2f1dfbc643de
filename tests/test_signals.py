"""SIGTERM finalises every file like Ctrl-C; after SIGKILL, ``etpc recover`` salvages the MCAP.

Real subprocesses receive real signals; the files are read back with ``mcap``'s own reader.
"""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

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


def _decoded(path):
    """Metadata and JSON messages by topic of a finalised MCAP file, with mcap's reader."""
    messages = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for _, channel, message in reader.iter_messages():
            if channel.message_encoding == "json":
                messages.setdefault(channel.topic, []).append(json.loads(message.data))
    return meta, messages


def _etpc(*argv):
    return subprocess.run([sys.executable, "-m", "etpc", *argv], env=ENV, capture_output=True,
                          text=True, timeout=120)


#: A run of one kind; a variant (its own CA delays: the file must keep the variant's scenario).
KILLED_RUNS = {"kind": ("experiment1", "controller.kind=proposed", [1, 10]),
               "variant": ("experiment2", "testbed.variants=[{label='short', network={ca={delay="
                           "{kind='uniform', low=1, high=4, hold=20}}}}]", [1, 4])}


@pytest.mark.parametrize("run", KILLED_RUNS)
def test_report_of_a_killed_testbed_run_is_the_summary_of_its_samples(tmp_path, run):
    scenario, setting, ca_bounds = KILLED_RUNS[run]
    proc = subprocess.Popen(
        [sys.executable, "-m", "etpc", "testbed", scenario, "--set", setting, "--quiet",
         "--mcap", str(tmp_path / "r.mcap"), "--out", str(tmp_path / "out")],
        env={**ENV, "MUJOCO_GL": "egl"}, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)
    part = _wait_for_part(tmp_path, proc, min_bytes=300_000)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert _etpc("recover", str(part)).returncode == 0
    text, as_json = _etpc("report", str(tmp_path / "r.mcap")), _etpc("report", str(
        tmp_path / "r.mcap"), "--json")
    assert text.returncode == as_json.returncode == 0, text.stderr + as_json.stderr
    s = json.loads(as_json.stdout)

    meta, m = _decoded(tmp_path / "r.mcap")
    ts = float(meta["run"]["Ts"])
    samples = ("/plant/output", "/reference", "/sensor/measurement", "/controller/command")
    n = min(len(m[topic]) for topic in samples)        # the last sample may be cut in half
    assert 100 < n < int(meta["run"]["planned_steps"]) == s["planned_steps"]
    err = [sum(abs(y - r) for y, r in zip(out["y_s"], ref["r"]))
           for out, ref in zip(m["/plant/output"][:n], m["/reference"][:n])]
    tail = err[-int(round(3.0 / ts)):]               # the summary's 3 s settling window
    t_end = m["/plant/output"][n - 1]["t"]
    assert (s["steps"], s["interrupted"], s["interrupted_at"]) == (n, True, t_end)
    assert math.isclose(s["iae"], math.fsum(err) * ts, rel_tol=1e-12)
    assert math.isclose(s["steady_state_error"], sum(tail) / len(tail), rel_tol=1e-12)
    assert s["max_abs_error"] == max(err)
    assert s["sc_transmissions"] == sum(msg["sent"] for msg in m["/sensor/measurement"][:n])
    assert s["ca_transmissions"] == sum(msg["fired"] for msg in m["/controller/command"][:n])
    for link in ("sc", "ca"):       # the link rules replayed on the sends: the same fates
        packets = [p for p in m[f"/network/{link}"] if p["send_step"] < n]
        assert s[f"{link}_lost"] == sum(p["lost"] for p in packets)
        assert s[f"{link}_disorder"] == sum(p["discarded"] for p in packets
                                           if p["arrival_step"] is not None)
    assert s["sc_disorder"] + s["ca_disorder"] > 0        # the disorder check checks something
    assert s["ca_bounds"] == ca_bounds
    assert f"{n}/{s['planned_steps']} samples" in text.stdout
    assert f"interrupted at t = {t_end:g} s (killed" in text.stdout

    # Killed before its first sample reached the disk: one line, exit status 2.
    empty = tmp_path / "empty.mcap"
    with open(empty, "wb") as fh:
        writer = Writer(fh)
        writer.start()
        for name in ("scenario", "run", "recovery"):
            writer.add_metadata(name, meta[name])
        writer.finish()
    out = _etpc("report", str(empty))
    assert out.returncode == 2 and out.stderr == (
        f"etpc: error: {empty}: no complete sample recorded; nothing to report\n")
