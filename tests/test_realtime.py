"""Real-time runs: the three nodes as processes on loopback, their faults, the exact replay.

Every run uses --speed 4 and a few seconds of scenario time; every wait is bounded (the
launcher's own limits, and the timeouts here). No test asserts a wall-clock duration.
"""

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from etpc.realtime import packets as pk
from etpc.realtime.experiment import run_realtime
from etpc.realtime.trace import realtime_scenario
from etpc.runner import links_from
from etpc.scenario import load_scenario

pytest.importorskip("mujoco")
from etpc.testbed.experiments import simulate_testbed  # noqa: E402

SPEED = 4.0
WAIT_S = 40.0


def _scenario(duration):
    return load_scenario("experiment1", [("controller.kind", "proposed"),
                                         ("run.duration", str(duration))])


def _wait_started(workdir, role="plant"):
    """Block (bounded) until the node says its run has started."""
    deadline = time.monotonic() + WAIT_S
    path = Path(workdir) / f"{role}.stderr"
    while time.monotonic() < deadline:
        if path.is_file() and "started" in path.read_text():
            return True
        time.sleep(0.01)
    return False


def _in_background(target):
    def on_started(procs, addr):
        threading.Thread(target=target, args=(procs, addr), daemon=True).start()
    return on_started


def _junk(rng, count, node_kinds):
    """``count`` datagrams, each invalid for a receiver of ``node_kinds``, with the reason."""
    out = []
    bad_kind = next(k for k in (pk.SENSOR, pk.CONTROL, 99) if k not in node_kinds)
    data_kind = pk.CONTROL if pk.CONTROL in node_kinds else pk.SENSOR    # payload of 1 value
    for i in range(count):
        case = i % 8
        if case == 0:                                    # random bytes, never our magic
            blob = rng.bytes(int(rng.integers(0, 120)))
            out.append(((b"X" + blob[1:]) if blob else blob, "size" if len(blob) < 32
                        else "magic"))
        elif case == 1:
            out.append((b"ETPX" + pk.encode(data_kind, 1, 0, [0.0])[4:], "magic"))
        elif case == 2:
            data = pk.encode(data_kind, 1, 0, [0.0])
            out.append((data[:4] + bytes([9]) + data[5:], "version"))
        elif case == 3:
            out.append((pk.encode(bad_kind, 1, 0, [0.0]), "kind"))
        elif case == 4:
            out.append((pk.encode(data_kind, 1, 0, [0.0, 1.0]), "size"))
        elif case == 5:
            out.append((pk.encode(data_kind, 1, 0, [0.0]) + b"\0" * 8, "size"))
        elif case == 6:
            out.append((pk.encode(data_kind, 1, 0, [np.inf]), "nonfinite"))
        else:
            out.append((pk.encode(data_kind, 10**12, 0, [0.0]), "window"))
    return out


def _met_own_draws(own, trace, log):
    """True when each packet the run sent met the delay and loss that ``own`` draws for it.
    Nothing late is not enough: under a flood the receiving kernel may drop a datagram, which
    the trace then records as lost."""
    steps = len(log["k"])
    for mine, met, sent in zip(links_from(own), links_from(trace),
                               (log["sc_sent"], log["ca_sent"])):
        (d0, l0), (d1, l1) = mine.draws(steps), met.draws(steps)
        sent = np.asarray(sent, bool)
        if (l0[sent] != l1[sent]).any() or (d0[sent & ~l0] != d1[sent & ~l0]).any():
            return False
    return True


def test_run_under_a_flood_completes_and_replays_exactly(tmp_path):
    """10 000 malformed datagrams at each node: each counted, run complete, replay exact."""
    kinds = {"plant": (pk.CONTROL, pk.HEARTBEAT, pk.HELLO),
             "controller": (pk.SENSOR, pk.START, pk.STOP),
             "shim": tuple(pk.KIND_NAMES)}
    rng = np.random.default_rng(1)
    floods = {role: _junk(rng, 10_000, k) for role, k in kinds.items()}
    sent = {}

    def flood(procs, addr):
        if not (_wait_started(tmp_path, "plant") and _wait_started(tmp_path, "controller")):
            return
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for start in range(0, 10_000, 250):
                for role, items in floods.items():
                    host, port = addr[role].rsplit(":", 1)
                    for data, _ in items[start:start + 250]:
                        s.sendto(data, (host, int(port)))
                        sent[role] = sent.get(role, 0) + 1
                time.sleep(0.004)

    scn = _scenario(6.0)
    run = run_realtime(scn, "proposed", tmp_path, simulate_testbed, speed=SPEED,
                       on_started=_in_background(flood))
    block = run.result.summary["realtime"]
    assert sent == {role: 10_000 for role in kinds}
    for role in kinds:
        expected = {}
        for _, reason in floods[role]:
            expected[reason] = expected.get(reason, 0) + 1
        got = {r: n for r, n in block["malformed"][role].items() if n}
        assert got == expected, role
    assert block["samples"] == block["planned_samples"] == 600
    assert all(n["status"] == "exit 0" for n in block["nodes"].values())
    assert block["links"]["sc"]["delivered"] > 0 and block["links"]["ca"]["delivered"] > 0
    # The replay is exact unless the watchdog replaced a command (never expected here).
    assert block["watchdog_samples"] == 0
    assert block["replay_max_abs_diff"] == 0.0 and block["replay_exact"]
    assert run.trace_path.is_file()
    own = realtime_scenario(scn, "proposed")
    if _met_own_draws(own, load_scenario(run.trace_path), run.result.log):
        # every packet met the scenario's own delay and loss: the run is `etpc testbed`
        offline = simulate_testbed(own, "proposed")
        assert np.array_equal(offline.log["y_s"], run.result.log["y_s"])
        summary = {k: v for k, v in run.result.summary.items() if k != "realtime"}
        assert summary == offline.summary


def test_killed_controller_trips_the_watchdog(tmp_path):
    killed = {}

    def kill(procs, addr):
        if _wait_started(tmp_path, "controller"):
            time.sleep(0.5 + 0.3)                     # 0.3 s lead, then 2 s of the run
            killed["ns"] = time.monotonic_ns()
            procs["controller"].kill()

    scn = _scenario(6.0)
    run = run_realtime(scn, "proposed", tmp_path, simulate_testbed, speed=SPEED,
                       on_started=_in_background(kill))
    block = run.result.summary["realtime"]
    pmeta = run.runs["plant"].report[0]
    assert block["nodes"]["controller"]["status"] == "killed by SIGKILL"
    assert any("controller node ended (killed by SIGKILL)" in e["event"]
               for e in block["events"])
    # the controller's last datagram, as the shim saw it, falls after the kill was asked for
    last = run.runs["shim"].report[0]["last_from_controller_ns"]
    assert last >= killed["ns"] - 2 * pmeta["period_ns"]
    k_last = (last - pmeta["epoch_ns"]) / pmeta["period_ns"]
    first = block["watchdog_events"][0]["k"]
    silence = pmeta["watchdog_samples"]
    assert silence == 10
    # and within one more sample (the shim's hop, under load) of the last arrival the
    # controller's datagrams allow: the CA link holds each for its delay (drawn per send
    # instant from the seed; experiment 1's reach 10 samples)
    ca_link = links_from(realtime_scenario(scn, "proposed"))[1]
    latest = max(j + int(ca_link.delays[j]) for j in range(int(k_last) + 1))
    assert k_last < first <= latest + silence + 2
    # the actuator acts within 100 ms + one sample of the last datagram it heard
    heard = block["watchdog_events"][0]["last_heard_ns"]
    gap = (pmeta["epoch_ns"] + first * pmeta["period_ns"] - heard) / pmeta["period_ns"]
    assert silence - 1 < gap <= silence + 1
    watch = run.result.log["u_applied"][first:]
    assert np.all(watch == 0) and len(watch) > 0
    assert run.result.summary["stop_reason"] is None            # roll stayed in its range
    assert np.max(np.abs(run.result.log["y_s"])) < np.radians(30)


def test_shim_dropping_everything(tmp_path):
    run = run_realtime(_scenario(3.0), "proposed", tmp_path, simulate_testbed, speed=SPEED,
                       shim_args=["--drop-all"])
    block = run.result.summary["realtime"]
    log = run.result.log
    assert block["samples"] == 300 and all(n["status"] == "exit 0"
                                           for n in block["nodes"].values())
    assert block["links"]["sc"]["delivered"] == 0 and block["links"]["ca"]["delivered"] == 0
    assert np.all(log["d_sc"] == -1)                             # no measurement ever arrived
    assert np.all(log["u_applied"] == 0)
    assert block["watchdog_events"][0]["k"] == 10 and block["watchdog_samples"] == 290
    # the controller kept stepping its ESO without measurements: (14) with ỹ absent
    assert np.any(log["z_hat"] != 0)


def test_signed_run_on_the_linear_plant(tmp_path):
    """--key end to end, with the core's linear plant: forged datagrams fail the HMAC check."""
    from etpc.runner import simulate_scenario
    key = tmp_path / "key"
    key.write_bytes(b"k" * 32)
    forged = pk.encode(pk.SENSOR, 1, 0, [0.0], key=b"not the key, but as long")

    def forge(procs, addr):
        if _wait_started(tmp_path, "controller"):
            host, port = addr["controller"].rsplit(":", 1)
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                for _ in range(100):
                    s.sendto(forged, (host, int(port)))

    scn = load_scenario("example2", [("controller.kind", "proposed"), ("run.duration", "4")])
    run = run_realtime(scn, "proposed", tmp_path, simulate_scenario, plant="linear",
                       speed=SPEED, key=key, on_started=_in_background(forge))
    block = run.result.summary["realtime"]
    assert block["malformed"]["controller"]["hmac"] == 100
    assert block["links"]["sc"]["delivered"] > 0 and block["links"]["ca"]["delivered"] > 0
    assert block["replay_exact"] and block["watchdog_samples"] == 0


def _processes_mentioning(text):
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if text in cmdline and "etpc" in cmdline:
            found.append(pid)
    return found


def test_sigterm_stops_every_node_and_finalises_the_mcap(tmp_path):
    from etpc.io.recording import read_recording
    out = tmp_path / "out"
    mcap = tmp_path / "run.mcap"
    env = dict(os.environ, MUJOCO_GL="egl")
    proc = subprocess.Popen([sys.executable, "-m", "etpc", "testbed", "experiment1",
                             "--realtime", "--speed", str(SPEED), "--set",
                             "controller.kind=proposed", "--set", "run.duration=30",
                             "--out", str(out), "--mcap", str(mcap), "--json", "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    try:
        assert _wait_started(out, "plant")
        time.sleep(0.8)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=WAIT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err.decode()
    assert _processes_mentioning(str(out)) == []
    assert mcap.is_file() and not mcap.with_name(mcap.name + ".part").exists()
    rec = read_recording(mcap)
    assert rec.summary["interrupted"] is True
    assert 0 < rec.summary["steps"] < 3000
    packets = rec.messages["/realtime/ca"]
    delivered = [m for m in packets if m["received_wall"] is not None]
    assert delivered and all(m["received_wall"] >= m["sent_wall"] for m in delivered)
    assert len(rec.messages["/plant/output"]) == rec.summary["steps"]
