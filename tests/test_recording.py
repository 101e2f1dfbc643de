"""MCAP recordings: schemas, ordering, packets, metadata, interruption, no effect on results."""

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from etpc.cli import main
from etpc.io.recording import SAMPLE_TOPICS, McapRecorder, read_recording
from etpc.runner import simulate_scenario
from etpc.scenario import load_raw, load_scenario
from etpc.simulate import LinearPlant

ROOT = Path(__file__).resolve().parents[1]

# Lossy, reordering SC link (independent delays) so that lost, discarded and in-flight packets
# all occur within a short run; a time-triggered sensor keeps packets in flight at the end.
LOSSY = [("run.duration", "3"),
         ("network.sc.delay", "{kind = 'uniform', low = 1, high = 12}"),
         ("network.sc.loss", "{kind = 'bernoulli', p = 0.25}"),
         ("network.sc.max_consecutive_losses", "2"), ("trigger.sigma_y", "0")]


@pytest.fixture(scope="module")
def lossy_run(tmp_path_factory):
    scn = load_scenario("example2", LOSSY)
    path = tmp_path_factory.mktemp("rec") / "lossy.mcap"
    result = simulate_scenario(scn, "proposed", [McapRecorder(path, scn, "proposed")])
    return scn, result, path


def _file_order(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        msgs = [(ch.topic, m.log_time, m.sequence, json.loads(m.data))
                for _, ch, m in reader.iter_messages(log_time_order=False)]
    return summary, msgs


def test_every_channel_has_a_json_schema_and_messages_validate(lossy_run):
    import jsonschema  # a test extra: the schemas are what Foxglove reads
    _, _, path = lossy_run
    summary, msgs = _file_order(path)
    topics = {ch.topic for ch in summary.channels.values()}
    assert set(SAMPLE_TOPICS) | {"/network/sc", "/network/ca", "/run/summary"} <= topics
    validators = {}
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        assert ch.message_encoding == "json" and schema.encoding == "jsonschema"
        schema = json.loads(schema.data)
        jsonschema.Draft202012Validator.check_schema(schema)
        validators[ch.topic] = jsonschema.Draft202012Validator(schema)
    for topic, _, _, msg in msgs:
        validators[topic].validate(msg)


def test_messages_are_time_ordered_with_a_sequence_per_channel(lossy_run):
    scn, result, path = lossy_run
    _, msgs = _file_order(path)
    times = [t for _, t, _, _ in msgs]
    assert times == sorted(times)
    for topic in {m[0] for m in msgs}:
        seqs = [s for tp, _, s, _ in msgs if tp == topic]
        assert seqs == list(range(1, len(seqs) + 1))  # MCAP sequences count from 1 here
    outputs = [(t, m) for tp, t, _, m in msgs if tp == "/plant/output"]
    assert [t for t, _ in outputs] == [round(k * scn["plant"]["Ts"] * 1e9)
                                       for k in range(result.summary["steps"])]
    np.testing.assert_allclose([m["y_s"] for _, m in outputs], result.log["y_s"])


def test_one_packet_message_per_packet_with_its_fate(lossy_run):
    _, result, path = lossy_run
    rec = read_recording(path)
    s = rec.summary
    for link, name in ((result.sc_link, "sc"), (result.ca_link, "ca")):
        got = rec.messages[f"/network/{name}"]
        assert len(got) == s[f"{name}_transmissions"] == round(s[f"{name}_rate"] * s["steps"])
        by_stamp = {m["timestamp"]: m for m in got}
        assert len(by_stamp) == len(got)
        last = s["steps"] - 1
        for pkt in link.packets:
            m = by_stamp[pkt.timestamp]
            assert m["lost"] == pkt.lost and m["discarded"] == pkt.discarded
            assert m["in_flight"] == (not pkt.lost and pkt.arrival > last)
            if m["arrival_step"] is not None:
                assert m["arrival_step"] == pkt.arrival
                assert m["delay_at_receiver"] == pkt.delay_at_receiver
    sc = rec.messages["/network/sc"]
    # The scenario is built so that every fate occurs; otherwise the checks above prove little.
    assert sum(m["lost"] for m in sc) == s["sc_lost"] > 0
    assert sum(m["discarded"] for m in sc) == s["sc_disorder"] > 0
    assert any(m["in_flight"] for m in sc)


def test_metadata_scenario_versions_seed(lossy_run):
    scn, _, path = lossy_run
    rec = read_recording(path)
    assert load_raw(tomllib.loads(rec.metadata["scenario"]["toml"])) == scn
    assert rec.scenario == scn
    assert rec.metadata["run"]["seed"] == str(scn["run"]["seed"])
    assert rec.metadata["run"]["variant"] == "proposed"
    assert {"python", "etpc", "numpy", "mcap"} <= set(rec.metadata["versions"])


def _cli_json(argv, capsys):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_recording_and_plotting_do_not_change_results(tmp_path, capsys):
    base = ["simulate", "example2", "--set", "run.duration=4", "--json", "--quiet"]
    plain = _cli_json(base, capsys)
    recorded = _cli_json(base + ["--mcap", str(tmp_path / "r.mcap"),
                                 "--plot", str(tmp_path / "r.png")], capsys)
    assert recorded == plain
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "r-delayfree.mcap", "r-nocomp.mcap", "r-proposed.mcap", "r.png"]
    reported = _cli_json(["report", *(str(tmp_path / f"r-{k}.mcap")
                                      for k in ("delayfree", "nocomp", "proposed"))]
                         + ["--json"], capsys)
    for kind, summary in plain["runs"].items():
        got = {k: v for k, v in reported["runs"][kind].items()
               if k not in ("variant", "planned_steps", "interrupted")}
        assert got == {k: v for k, v in summary.items() if k != "paper_k_w"}


class TelemetryPlant(LinearPlant):
    """A linear plant that also reports fake motors and joints, as the test-bed adapter does."""

    def __init__(self, plant, x0):
        super().__init__(plant, x0)
        self.reported = []

    def telemetry(self):
        motors = np.clip(np.r_[self.state, -self.state] * 3.0, -10, 10)
        out = {"motors": motors.tolist(), "joints": self.state.tolist()}
        self.reported.append(out)
        return out


def test_testbed_topics_come_from_telemetry(tmp_path):
    from etpc.runner import build_run
    scn = load_scenario("example2", [("run.duration", "1")])
    parts = build_run(scn, "proposed")
    plant = TelemetryPlant(parts.plant, parts.x0)
    path = tmp_path / "tb.mcap"
    res = simulate_scenario(scn, "proposed", [McapRecorder(path, scn, "proposed")], plant)
    assert res.summary == simulate_scenario(scn, "proposed").summary
    rec = read_recording(path)
    assert [m["voltages"] for m in rec.messages["/testbed/motors"]] == \
        [r["motors"] for r in plant.reported]
    assert [m["positions"] for m in rec.messages["/testbed/joints"]] == \
        [r["joints"] for r in plant.reported]
    assert len(plant.reported) == res.summary["steps"]
    plain = tmp_path / "plain.mcap"
    simulate_scenario(scn, "proposed", [McapRecorder(plain, scn, "proposed")])
    assert "/testbed/motors" not in read_recording(plain).messages


class FailingPlant(LinearPlant):
    def __init__(self, plant, x0, fail_at):
        super().__init__(plant, x0)
        self.k, self.fail_at = 0, fail_at

    def output(self):
        if self.k == self.fail_at:
            raise RuntimeError("sensor cable pulled")
        self.k += 1
        return super().output()


def test_an_exception_leaves_a_readable_file(tmp_path):
    from etpc.runner import build_run
    scn = load_scenario("example1")
    parts = build_run(scn, "proposed")
    path = tmp_path / "fail.mcap"
    with pytest.raises(RuntimeError, match="cable"):
        simulate_scenario(scn, "proposed", [McapRecorder(path, scn, "proposed")],
                          FailingPlant(parts.plant, parts.x0, 7))
    rec = read_recording(path)
    assert len(rec.messages["/plant/output"]) == 7
    assert rec.summary["steps"] == 7 and rec.summary["interrupted"] is True
    assert not list(tmp_path.glob("*.part"))


def test_divergence_leaves_a_readable_file(tmp_path, capsys):
    path = tmp_path / "div.mcap"
    out = _cli_json(["simulate", "example1", "--set", "run.divergence_bound=0.2", "--json",
                     "--mcap", str(path)], capsys)
    rec = read_recording(path)
    assert out["stable"] is False and rec.summary["stable"] is False
    assert rec.summary["interrupted"] is False
    assert rec.summary["stop_reason"] == out["stop_reason"] is not None
    assert len(rec.messages["/plant/output"]) == out["steps"] < rec.summary["planned_steps"]


def test_sigint_leaves_a_readable_file_and_plot(tmp_path):
    path = tmp_path / "long.mcap"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "etpc", "simulate", "example2", "--set", "run.duration=2000",
         "--set", "controller.kind=proposed", "--mcap", str(path), "--quiet",
         "--plot", str(tmp_path / "long.png")],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # a suite started in the background inherits an ignored SIGINT: give the run Ctrl-C
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while (not list(tmp_path.glob("long.mcap.*.part")) and proc.poll() is None
           and time.monotonic() < deadline):
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    rec = read_recording(path)
    s = rec.summary
    assert s["interrupted"] is True and 0 < s["steps"] < s["planned_steps"]
    assert len(rec.messages["/plant/output"]) == s["steps"]
    assert len(rec.messages["/network/sc"]) == s["sc_transmissions"]
    assert (tmp_path / "long.png").stat().st_size > 10_000  # the plot of what ran


def test_report_and_output_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file")
    for argv in (["report", str(bad)], ["report", str(tmp_path / "missing.mcap")],
                 ["simulate", "example1", "--mcap", str(tmp_path / "no" / "dir.mcap")],
                 ["simulate", "example1", "--plot", str(tmp_path / "no" / "dir.png")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("etpc: error:"), err


def test_report_prints_and_plots(tmp_path, capsys):
    path = tmp_path / "one.mcap"
    assert main(["simulate", "example1", "--set", "run.duration=3", "--mcap", str(path)]) == 0
    capsys.readouterr()
    assert main(["report", str(path), "--plot", str(tmp_path / "one.png")]) == 0
    out = capsys.readouterr().out
    assert "30/30 samples" in out and "sc_rate" in out
    assert (tmp_path / "one.png").stat().st_size > 10_000
