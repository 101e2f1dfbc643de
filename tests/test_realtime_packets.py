"""The real-time packet layout, its validator, the trace scenario and the node commands' errors
(no node runs here: see test_realtime.py)."""

import doctest
import importlib
import socket
import struct
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from etpc.realtime import packets as pk
from etpc.realtime.trace import link_trace, trace_scenario
from etpc.runner import links_from, simulate_scenario
from etpc.scenario import load_scenario
from etpc.simulate import result_of_log
from etpc.toml_dump import write_toml

KEY = b"0123456789abcdef0123456789abcdef"
LENGTHS = pk.payload_lengths(1, 1)


@pytest.mark.parametrize("name", ["packets", "transport", "node", "plant_node", "trace",
                                  "controller_node", "shim", "launch", "experiment", "cli"])
def test_doctests(name):
    module = importlib.import_module(f"etpc.realtime.{name}")
    assert doctest.testmod(module).failed == 0


def test_layout_matches_the_documented_offsets():
    data = pk.encode(pk.SENSOR, 0x0102030405060708, 42, [1.5], ack=-1)
    assert data[0:4] == b"ETPC" and data[4] == pk.VERSION and data[5] == pk.SENSOR
    assert struct.unpack("!H", data[6:8]) == (1,)
    assert struct.unpack("!q", data[8:16]) == (0x0102030405060708,)
    assert struct.unpack("!q", data[16:24]) == (42,)
    assert struct.unpack("!q", data[24:32]) == (-1,)
    assert struct.unpack("!d", data[32:40]) == (1.5,)
    assert len(data) == 40


def _valid(**kw):
    return pk.encode(kw.pop("kind", pk.SENSOR), kw.pop("k", 5), 0, kw.pop("payload", [0.25]),
                     **kw)


@pytest.mark.parametrize("data, reason", [
    (b"", "size"),
    (_valid()[:-1], "size"),
    (_valid() + b"\0", "size"),
    (b"XTPC" + _valid()[4:], "magic"),
    (_valid()[:4] + b"\x02" + _valid()[5:], "version"),
    (_valid(kind=pk.CONTROL), "kind"),                     # a sensor receiver here
    (_valid()[:5] + b"\x63" + _valid()[6:], "kind"),
    (_valid(payload=[float("nan")]), "nonfinite"),
    (_valid(payload=[float("-inf")]), "nonfinite"),
    (_valid(k=11), "window"),
    (_valid(k=-1), "window"),
    (_valid(k=5, ack=6), "window"),
])
def test_each_bad_datagram_is_dropped_under_its_reason(data, reason):
    v = pk.Validator({pk.SENSOR: 1, pk.START: 3}, window=(0, 10))
    assert v.check(data) is None
    assert v.dropped[reason] == 1 and v.malformed == 1 and v.accepted == 0


def test_a_valid_datagram_decodes():
    v = pk.Validator({pk.SENSOR: 1}, window=(0, 10))
    pkt = v.check(_valid(ack=3))
    assert (pkt.kind, pkt.k, pkt.ack, pkt.payload) == (pk.SENSOR, 5, 3, (0.25,))


def test_hmac_is_required_and_checked():
    keyed = pk.Validator({pk.SENSOR: 1}, key=KEY, window=(0, 10))
    signed = _valid(key=KEY)
    assert keyed.check(signed) is not None
    assert keyed.check(_valid()) is None and keyed.dropped["size"] == 1     # no trailer
    tampered = bytearray(signed)
    tampered[33] ^= 1
    assert keyed.check(bytes(tampered)) is None and keyed.dropped["hmac"] == 1
    assert keyed.check(_valid(key=b"another key of 16+ bytes")) is None
    assert keyed.dropped["hmac"] == 2
    plain = pk.Validator({pk.SENSOR: 1}, window=(0, 10))
    assert plain.check(signed) is None and plain.dropped["size"] == 1


def test_key_file(tmp_path):
    (tmp_path / "short").write_bytes(b"abc\n")
    (tmp_path / "ok").write_bytes(KEY + b"\n")
    assert pk.load_key(tmp_path / "ok") == KEY
    with pytest.raises(ValueError, match="--key"):
        pk.load_key(tmp_path / "short")
    with pytest.raises(ValueError, match="--key"):
        pk.load_key(tmp_path / "missing")


@settings(max_examples=300, deadline=None)
@given(st.lists(st.binary(max_size=120), max_size=30))
def test_random_bytes_never_crash_and_are_all_counted(blobs):
    v = pk.Validator(LENGTHS, key=KEY, window=(0, 100))
    for blob in blobs:
        assert v.check(blob) is None
    assert v.malformed == len(blobs)


def _trace_of(result):
    """(sent, arrivals, planned) of each link of an offline run, as the nodes and shim log
    them."""
    out = {}
    for name, link, sent in (("sc", result.sc_link, result.log["sc_sent"]),
                             ("ca", result.ca_link, result.log["ca_sent"])):
        arrivals = np.array([[p.timestamp, 0, 0, p.arrival] for p in link.packets
                             if not p.lost and p.arrival < len(sent)], np.int64).reshape(-1, 4)
        planned = {p.timestamp: -1 if p.lost else p.arrival for p in link.packets}
        out[name] = (sent, arrivals, planned)
    return out


def test_the_trace_scenario_replays_a_run_bit_for_bit(tmp_path):
    """A lossy, reordering run written as a trace and run again gives the same samples."""
    scn = load_scenario("example2", [("run.duration", "8"), ("controller.kind", "proposed"),
                                     ("controller.applied_inputs", "acknowledged"),
                                     ("network.sc.delay", "[1, 6]"),
                                     ("network.sc.loss", "{kind = 'bernoulli', p = 0.2}"),
                                     ("network.sc.max_consecutive_losses", "3"),
                                     ("network.ca.loss", "{kind = 'bernoulli', p = 0.3}"),
                                     ("network.ca.max_consecutive_losses", "2")])
    first = simulate_scenario(scn, "proposed")
    assert first.summary["sc_lost"] > 0 and first.summary["sc_disorder"] > 0
    steps = first.summary["steps"]
    traces = {}
    for name, (sent, arrivals, planned) in _trace_of(first).items():
        delays, lost = link_trace(sent, arrivals, steps, planned)
        traces[name] = (delays, lost, sent)
    bounds = {"sc": first.sc_link.bounds, "ca": first.ca_link.bounds}
    path = tmp_path / "trace.toml"
    write_toml(path, trace_scenario(scn, traces, bounds))
    again = simulate_scenario(load_scenario(path), "proposed")
    for key in ("y_s", "u", "u_applied", "d_sc", "d_ca", "sc_sent", "ca_sent"):
        assert np.array_equal(first.log[key], again.log[key]), key
    assert again.sc_link.bounds == first.sc_link.bounds
    # The summary of a run from its log alone (what a real-time run has) is the offline one's.
    log = {key: first.log[key] for key in ("k", "y", "y_s", "r", "u", "sc_sent", "ca_sent")}
    rebuilt = result_of_log("proposed", log, *links_from(load_scenario(path)), first.controller,
                            None)
    assert rebuilt.summary == first.summary
    for key in ("violation_sc", "violation_ca"):
        assert np.array_equal(log[key], first.log[key]), key
    for name in ("sc_link", "ca_link"):
        assert _fates(getattr(rebuilt, name)) == _fates(getattr(first, name)), name


def _fates(link):
    return [(p.timestamp, p.arrival, p.discarded, p.delay_at_receiver) for p in link.packets]


def _node(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "etpc", "node", *args], capture_output=True,
                          text=True, timeout=timeout)


def test_port_in_use_is_one_line():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        res = _node("controller", "example1", "--set", "controller.applied_inputs=acknowledged",
                    "--listen", f"127.0.0.1:{port}", "--peer", "127.0.0.1:9")
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and f"--listen 127.0.0.1:{port}" in lines[0] and "in use" in lines[0]


@pytest.mark.parametrize("args, needle", [
    (["--listen", "0.0.0.0:0", "--peer", "127.0.0.1:9"], "--listen: 0.0.0.0 is beyond"),
    (["--peer", "192.0.2.1:9"], "--peer: 192.0.2.1 is beyond"),
    (["--peer", "nonsense"], "--peer: expected HOST:PORT"),
    (["--peer", "127.0.0.1:9", "--peer", "127.0.0.1:10"], "--peer: the controller node takes 1"),
    (["--peer", "127.0.0.1:9", "--speed", "0"], "--speed"),
])
def test_bad_node_arguments_are_one_line(args, needle):
    res = _node("controller", "example1", *args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], res.stderr


def test_beyond_loopback_with_a_key_is_allowed_to_start(tmp_path):
    """With --key the exposure check passes; the node then stops at the oracle check."""
    (tmp_path / "key").write_bytes(KEY)
    res = _node("controller", "example1", "--peer", "192.0.2.1:9", "--key", str(tmp_path / "key"))
    assert res.returncode == 2 and "applied_inputs" in res.stderr


def test_warm_up_leaves_the_run_as_it_was():
    """The nodes load the compiled rules before sample 0; the run must not notice."""
    from etpc.realtime.node import warm_up
    from etpc.realtime.trace import realtime_scenario
    from etpc.runner import build_run
    from etpc.simulate import LinearPlant

    scn = realtime_scenario(load_scenario("example2", [("run.duration", "1")]), "proposed")
    warm, fresh = build_run(scn, "proposed"), build_run(scn, "proposed")
    plant = LinearPlant(warm.plant, warm.x0)
    warm_up(warm, plant)
    assert np.array_equal(plant.state, warm.x0)
    y = np.array([0.3])
    for k in range(20):
        (held_w, fired_w), (held_f, fired_f) = (p.sensor_trigger.update(y * k)
                                                for p in (warm, fresh))
        assert fired_w == fired_f and np.array_equal(held_w, held_f), k
        T = None if k < 2 else k - 2
        a = warm.controller.step(k, T, None if T is None else y, warm.signals.r[k], -1)
        b = fresh.controller.step(k, T, None if T is None else y, fresh.signals.r[k], -1)
        assert all(np.array_equal(u, v) for u, v in zip(a, b)), k
    for link in ("sc_link", "ca_link"):
        assert getattr(warm, link).packets == []


def test_nodes_leave_real_time_priority_for_their_teardown():
    """Report writing and interpreter exit must not run at SCHED_FIFO (they starve the others)."""
    code = ("import os; from etpc.realtime.node import realtime_priority, normal_priority; "
            "got = realtime_priority(1); normal_priority(); "
            "print(got, os.sched_getscheduler(0) == os.SCHED_OTHER)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True).stdout.split()
    if out[0] != "fifo":
        pytest.skip("SCHED_FIFO not permitted here")
    assert out[1] == "True"
