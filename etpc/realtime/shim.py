"""The impairment shim: the scenario's two links, in user space, between plant and controller.

One socket; ``peers = [plant, controller]``. Sensor, start and stop packets go to the
controller, control, heartbeat and hello packets to the plant. Each sensor packet k gets the
fate :meth:`etpc.network.Link.send` gives instant k on the scenario's SC link (its delay and
loss models, seeded from ``run.seed`` exactly as offline, with the cap N on consecutive
losses), each control packet that of the CA link. A packet due at sample a is released at
``SC_PHASE`` of sample a (sensor: before the controller steps at a) or ``CA_PHASE`` before
boundary a (control: before the actuator applies at a); a packet already past its release
time goes at once. A control packet with delay 0 therefore reaches the actuator one sample
late: in real time the actuator cannot apply at k what the controller computes after it
samples at k.

Heartbeats, hello, start and stop pass without delay or loss: they tell the plant that the
controller node and the shim are alive, they carry no control. With ``drop_all`` every
datagram of the run is dropped, only the handshake and stop pass (the fault test of a dead
network). Every packet's planned and
actual release time is logged.
"""

from __future__ import annotations

import heapq
import select
import time

import numpy as np

from . import packets as pk
from .node import (
    CA_PHASE,
    SC_PHASE,
    NodeConfig,
    StopFlag,
    epoch_from_start,
    normal_priority,
    send,
    write_report,
)
from .transport import SampleClock, drain, is_loopback

__all__ = ["run_shim"]

_TO_CONTROLLER = (pk.SENSOR, pk.START, pk.STOP)
_DATA = {pk.SENSOR: 0, pk.CONTROL: 1}


def run_shim(parts, cfg: NodeConfig, drop_all: bool = False) -> dict:
    """Forward one real-time run through the links of ``parts``; returns the report's meta.

    Parameters
    ----------
    parts : etpc.runner.RunParts
        Its ``sc_link`` and ``ca_link`` decide every packet's delay and loss.
    cfg : NodeConfig
        ``peers``: [plant address, controller address].
    drop_all : bool
        Drop every datagram after the handshake (fault injection).
    """
    plant = parts.plant
    lengths = pk.payload_lengths(plant.p, plant.m)
    back = max(100, 4 * (max(parts.sc_link.bounds[1], parts.ca_link.bounds[1]) + 1))
    validator = pk.Validator(lengths, cfg.key, (0, -1))
    links = (parts.sc_link, parts.ca_link)
    phases = (SC_PHASE, CA_PHASE)
    stop = StopFlag()
    sock = cfg.sock
    plant_addr, ctrl_addr = cfg.peers
    counts = {"forwarded": 0, "dropped_by_model": 0, "dropped_all": 0, "send_errors": 0,
              "out_of_order": 0}
    steps = parts.signals.steps
    clock = None
    last_k = {pk.SENSOR: -1, pk.CONTROL: -1, pk.HEARTBEAT: -1}
    queue = []           # (release_ns, seq, data, addr, record index or -1)
    records = []         # [link, k, recv_ns, planned_sample, planned_ns, released_ns]
    seq = 0
    last_from_controller = -1
    stop_at = None       # when to leave after the plant's stop packet (ns)
    give_up = time.monotonic() + cfg.handshake_timeout
    while not stop:
        now = time.monotonic_ns()
        while queue and queue[0][0] <= now:
            _, _, data, addr, idx = heapq.heappop(queue)
            t = send(sock, addr, data, counts)
            if idx >= 0:
                records[idx][5] = t
            counts["forwarded"] += 1
        # After the plant's stop packet, listen one more sample: the controller's step at the
        # plant's last sample comes after it, and its packets must be logged (in flight).
        if stop_at is not None and not queue and now >= stop_at:
            break
        if clock is None:
            if time.monotonic() > give_up:
                break
        elif now > clock.at(steps + 2 * back):
            break
        timeout = 0.005 if not queue else max(0.0, min(0.005, (queue[0][0] - now) / 1e9))
        ready, _, _ = select.select([sock], [], [], timeout)
        if not ready:
            continue
        for data, t in drain(sock):
            if clock is not None:
                current = int(clock.sample_of(t))
                validator.window = (current - back, min(current + 1, steps - 1))
            pkt = validator.check(data)
            if pkt is None:
                continue
            addr = ctrl_addr if pkt.kind in _TO_CONTROLLER else plant_addr
            if addr is plant_addr:
                last_from_controller = t
            if pkt.kind == pk.START and clock is None:
                clock = SampleClock(epoch_from_start(pkt, t, is_loopback(plant_addr[0])),
                                    plant.Ts, cfg.speed)
            if pkt.kind == pk.STOP and stop_at is None:
                stop_at = clock.at(pkt.k + 1) if clock is not None else t
            if pkt.kind in last_k:
                if pkt.k <= last_k[pkt.kind]:      # a duplicate or replayed datagram
                    counts["out_of_order"] += 1
                    continue
                last_k[pkt.kind] = pkt.k
            if drop_all and clock is not None and pkt.kind not in (pk.START, pk.STOP):
                counts["dropped_all"] += 1
                continue
            if pkt.kind not in _DATA:
                heapq.heappush(queue, (t, seq, data, addr, -1))
                seq += 1
                continue
            which = _DATA[pkt.kind]
            fate = links[which].send(pkt.k, None)
            if fate.lost:
                counts["dropped_by_model"] += 1
                records.append([which, pkt.k, t, -1, -1, -1])
                continue
            planned = max(t, clock.at(fate.arrival, phases[which]))
            records.append([which, pkt.k, t, fate.arrival, planned, -1])
            heapq.heappush(queue, (planned, seq, data, addr, len(records) - 1))
            seq += 1
    normal_priority()
    meta = {"role": "shim", "epoch_ns": None if clock is None else clock.epoch_ns,
            "counts": counts,
            "scheduler": cfg.extra.get("scheduler", "other"), "dropped": validator.dropped,
            "accepted": validator.accepted,
            "stop_reason": None if not stop else f"stopped by {stop.reason}",
            "drop_all": drop_all, "last_from_controller_ns": last_from_controller}
    write_report(cfg.report, meta, records=np.array(records, np.int64).reshape(-1, 6))
    return meta
