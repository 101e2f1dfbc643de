"""The plant node: plant, smart sensor and actuator on the sample clock.

The plant node owns the clock. It waits for the controller's hello (through the shim), fixes
sample 0 at ``LEAD_S`` later and answers every hello with a start packet carrying the time left
until then. At each sample boundary k it does what :func:`etpc.simulate.closed_loop` does at k
on the plant's side, in the same order:

1. read y_k; the sensor trigger (19) decides; if it fires, send a sensor packet
   (k, ỹ_k, ack = timestamp of the control packet applied over [k−1, k));
2. take every control packet that has arrived (timestamps up to k): the newest wins
   (Assumption 2), older ones are counted as disorder;
3. watchdog: when no datagram from the controller side (control or heartbeat) has arrived for
   ``watchdog`` seconds of scenario time, apply zero roll command (the bias voltages only)
   until one arrives again; every such event is reported;
4. apply ū_k (zero before the first control packet) and advance the plant one sample with
   w_k held (ZOH); the run stops early when ``plant.check`` gives a reason (e.g. the roll
   range of the test-bed).

The plant is any object with the :class:`etpc.simulate.LinearPlant` interface; the MuJoCo
Hover comes from the ``etpc.plants`` entry point ``testbed``.
"""

from __future__ import annotations

import math
import select
import sys
import time

import numpy as np

from . import packets as pk
from .node import (
    HELLO_PERIOD_S,
    LEAD_S,
    SLOT,
    NodeConfig,
    SampleBuffer,
    StopFlag,
    normal_priority,
    send,
    write_report,
)
from .transport import NodeError, SampleClock, drain

__all__ = ["run_plant_node", "watchdog_samples"]


def watchdog_samples(silence: float, Ts: float) -> int:
    """Samples of silence after which the watchdog acts (at least one).

    Examples
    --------
    >>> watchdog_samples(0.1, 0.01)
    10
    """
    if not math.isfinite(silence) or silence <= 0:
        raise ValueError(f"--watchdog: expected a number of seconds > 0, got {silence}")
    return max(1, math.ceil(silence / Ts - 1e-9))


def _wait_hello(cfg, validator, stop):
    """Block (bounded) until a hello arrives; returns its arrival time."""
    deadline = time.monotonic() + cfg.handshake_timeout
    while not stop and time.monotonic() < deadline:
        ready, _, _ = select.select([cfg.sock], [], [], 0.05)
        if ready:
            for data, t in drain(cfg.sock):
                pkt = validator.check(data)
                if pkt is not None and pkt.kind == pk.HELLO:
                    return t
    raise NodeError(f"plant node: stopped by {stop.reason} before the run started" if stop
                    else f"plant node: no hello from the controller within "
                    f"{cfg.handshake_timeout:g} s (is the shim running?)")


def run_plant_node(parts, plant_sim, cfg: NodeConfig, watchdog: float = 0.1) -> dict:
    """Run the plant side of one real-time run; returns the report's ``meta``.

    Parameters
    ----------
    parts : etpc.runner.RunParts
        The run (sensor trigger, signals, divergence bound, plant model).
    plant_sim : LinearPlant or compatible
    cfg : NodeConfig
        ``peers[0]``: where sensor packets go (the shim).
    watchdog : float
        Silence (scenario seconds) after which zero command is applied.
    """
    plant = parts.plant
    steps = parts.signals.steps
    w_all = parts.signals.omega + parts.signals.omega_u
    silence = watchdog_samples(watchdog, plant.Ts)
    lengths = pk.payload_lengths(plant.p, plant.m)
    back = max(100, 4 * (parts.ca_link.bounds[1] + 1))
    validator = pk.Validator({kind: lengths[kind] for kind in (pk.CONTROL, pk.HEARTBEAT,
                                                              pk.HELLO)}, cfg.key, (0, 0))
    stop = StopFlag()
    peer, key, sock = cfg.peers[0], cfg.key, cfg.sock
    counts = {"sc_sent": 0, "heartbeats": 0, "hellos": 0}
    _wait_hello(cfg, validator, stop)
    epoch = time.monotonic_ns() + int(LEAD_S * 1e9)
    clock = SampleClock(epoch, plant.Ts, cfg.speed)

    def start_packet():
        now = time.monotonic_ns()
        return pk.encode(pk.START, 0, now, [float(epoch - now), cfg.speed, float(steps)],
                         key=key)

    send(sock, peer, start_packet(), counts)
    print(f"etpc node plant: started; sample 0 in {LEAD_S * 1e3:.0f} ms, {steps} samples of "
          f"{clock.period_ns / 1e6:g} ms", file=sys.stderr, flush=True)
    next_start = time.monotonic_ns() + int(HELLO_PERIOD_S * 1e9)
    while time.monotonic_ns() < epoch - clock.spin_ns - 2_000_000 and not stop:
        time.sleep(0.001)
        for data, _ in drain(sock):
            pkt = validator.check(data)
            if pkt is not None and pkt.kind == pk.HELLO:
                counts["hellos"] += 1
                if time.monotonic_ns() >= next_start:
                    send(sock, peer, start_packet(), counts)
                    next_start = time.monotonic_ns() + int(HELLO_PERIOD_S * 1e9)

    nx = np.size(plant_sim.state)
    log = {"x": np.zeros((steps, nx)), "y": np.zeros((steps, plant.p)),
           "y_s": np.zeros((steps, plant.ps)), "u_applied": np.zeros((steps, plant.m)),
           "sc_sent": np.zeros(steps, bool), "sc_send_ns": np.full(steps, -1, np.int64),
           "ca_ts": np.full(steps, -1, np.int64), "watchdog": np.zeros(steps, bool),
           "lateness_ns": np.zeros(steps, np.int64), "work_ns": np.zeros(steps, np.int64),
           "miss": np.zeros(steps, bool)}
    buf = SampleBuffer()     # control packets
    events = []
    u_zero = np.zeros(plant.m)
    last_heard, last_heard_ns = 0, epoch
    stop_reason = stopped_by = None
    k_done = 0
    slot_ns = int(SLOT * clock.period_ns)
    for k in range(steps):
        if stop:
            stopped_by = f"{stop.reason} at sample {k}"
            break
        start = clock.at(k)
        log["lateness_ns"][k] = clock.wait_until(start)
        y, y_s = plant_sim.output()
        log["x"][k] = plant_sim.state
        y_held, fired = parts.sensor_trigger.update(y)
        if fired:
            log["sc_send_ns"][k] = send(sock, peer, pk.encode(pk.SENSOR, k, time.monotonic_ns(),
                                                              y_held, ack=buf.timestamp,
                                                              key=key), counts)
            counts["sc_sent"] += 1
        validator.window = (k - back, k + 1)
        for data, t in drain(sock):
            pkt = validator.check(data)
            if pkt is None:
                continue
            if pkt.kind == pk.HELLO:      # a controller that missed the start packet
                counts["hellos"] += 1
                send(sock, peer, start_packet(), counts)
                continue
            last_heard, last_heard_ns = k, t
            if pkt.kind == pk.CONTROL:
                buf.offer(pkt, t)
            else:
                counts["heartbeats"] += 1
        buf.take(k)
        silent = k - last_heard >= silence
        if silent and (k == 0 or not log["watchdog"][k - 1]):
            events.append({"k": k, "t": k * plant.Ts, "event": "watchdog",
                           "silence_samples": k - last_heard, "last_heard_ns": last_heard_ns})
            print(f"etpc node plant: watchdog: no datagram from the controller for "
                  f"{(k - last_heard) * plant.Ts * 1e3:.0f} ms at t = {k * plant.Ts:.2f} s; "
                  "applying zero roll command", file=sys.stderr)
        elif not silent and k > 0 and log["watchdog"][k - 1]:
            events.append({"k": k, "t": k * plant.Ts, "event": "watchdog cleared"})
        ca_ts = buf.timestamp
        u_applied = u_zero if (silent or ca_ts < 0) else np.array(buf.packet.payload)
        log["watchdog"][k] = silent
        log["y"][k], log["y_s"][k], log["u_applied"][k] = y, y_s, u_applied
        log["sc_sent"][k], log["ca_ts"][k] = fired, ca_ts
        plant_sim.advance(u_applied, w_all[k])
        done = time.monotonic_ns()
        log["work_ns"][k] = done - start
        log["miss"][k] = done - start > slot_ns
        k_done = k + 1
        reason = plant_sim.check(parts.divergence_bound)
        if reason is not None:
            stop_reason = f"t = {(k + 1) * plant.Ts:.2f} s: {reason}"
            break
    for _ in range(3):
        send(sock, peer, pk.encode(pk.STOP, k_done, time.monotonic_ns(), key=key), counts)
    normal_priority()
    counts["ca_disorder"] = buf.disorder
    meta = {"role": "plant", "epoch_ns": epoch, "period_ns": clock.period_ns, "steps": k_done,
            "planned_steps": steps, "stop_reason": stop_reason,
            "stopped_by": stopped_by, "events": events,
            "counts": counts,
            "scheduler": cfg.extra.get("scheduler", "other"), "dropped": validator.dropped,
            "accepted": validator.accepted,
            "watchdog_samples": silence}
    write_report(cfg.report, meta, arrivals=buf.arrival_array(),
                 **{key_: val[:k_done] for key_, val in log.items()})
    return meta
