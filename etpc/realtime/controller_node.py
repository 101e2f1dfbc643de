"""The controller node: :class:`etpc.controller.ETPController` on the plant's sample grid.

It sends hello packets (every ``HELLO_PERIOD_S``) until the plant's start packet arrives; the
start packet says how far away sample 0 is, which fixes the grid on this node's clock. At
``CONTROLLER_PHASE`` of every sample k it does what :func:`etpc.simulate.closed_loop` does at
k on the controller's side:

1. take every sensor packet that has arrived with a timestamp up to k; the buffer keeps the
   newest (Assumption 2) and the delay is measured from timestamps, d_k = k − T;
2. :meth:`ETPController.step` (law (10), trigger (8)-(9), ESO (14) with the acknowledgement
   the packet carries); if the trigger fired send a control packet (k, u_k); and in every
   sample a heartbeat (k), which the shim passes at once, so that the actuator's watchdog hears
   the controller even while control packets are delayed or the trigger is silent.

It records each step's compute time and counts a deadline miss when its work ends more than
``SLOT`` periods after its start. The applied inputs of (17) must come from acknowledgements
(``controller.applied_inputs = "acknowledged"``): over a network only a simulator can know
them.
"""

from __future__ import annotations

import math
import select
import sys
import time

import numpy as np

from . import packets as pk
from .node import (
    CONTROLLER_PHASE,
    HELLO_PERIOD_S,
    SLOT,
    NodeConfig,
    SampleBuffer,
    StopFlag,
    epoch_from_start,
    normal_priority,
    send,
    write_report,
)
from .transport import NodeError, SampleClock, drain, is_loopback

__all__ = ["run_controller_node"]


def _handshake(cfg, validator, stop, counts):
    """Send hellos until a start packet arrives; returns (epoch_ns, steps)."""
    deadline = time.monotonic() + cfg.handshake_timeout
    hello = pk.encode(pk.HELLO, 0, 0, key=cfg.key)
    while not stop and time.monotonic() < deadline:
        send(cfg.sock, cfg.peers[0], hello, counts)
        ready, _, _ = select.select([cfg.sock], [], [], HELLO_PERIOD_S)
        if not ready:
            continue
        for data, t in drain(cfg.sock):
            pkt = validator.check(data)
            if pkt is not None and pkt.kind == pk.START:
                _, speed, steps = pkt.payload
                if not math.isclose(speed, cfg.speed):
                    raise NodeError(f"--speed: the plant runs at {speed:g}, this node at "
                                    f"{cfg.speed:g}")
                return epoch_from_start(pkt, t, is_loopback(cfg.peers[0][0])), int(steps)
    raise NodeError(f"controller node: stopped by {stop.reason} before the run started" if stop
                    else f"controller node: no start packet from the plant within "
                    f"{cfg.handshake_timeout:g} s")


def _read(sock, validator, buf, plant_end):
    """Offer every waiting sensor packet to ``buf``; returns the samples the plant ran, from
    its stop packet (None before one arrived)."""
    for data, t in drain(sock):
        pkt = validator.check(data)
        if pkt is None or pkt.kind == pk.START:
            continue
        if pkt.kind == pk.STOP:
            plant_end = pkt.k if plant_end is None else min(plant_end, pkt.k)
            continue
        buf.offer(pkt, t)
    return plant_end


def run_controller_node(parts, cfg: NodeConfig) -> dict:
    """Run the controller side of one real-time run; returns the report's ``meta``.

    Parameters
    ----------
    parts : etpc.runner.RunParts
        Its ``controller`` must use ``applied_inputs = "acknowledged"``.
    cfg : NodeConfig
        ``peers[0]``: where control packets go (the shim).
    """
    controller = parts.controller
    if controller.applied_inputs != "acknowledged":
        raise NodeError("controller.applied_inputs: the controller node needs \"acknowledged\" "
                        "(only a simulator knows the applied inputs of \"oracle\")")
    plant = parts.plant
    lengths = pk.payload_lengths(plant.p, plant.m)
    back = max(100, 4 * (parts.sc_link.bounds[1] + 1))
    validator = pk.Validator({kind: lengths[kind] for kind in (pk.SENSOR, pk.START, pk.STOP)},
                             cfg.key, (0, 0))
    stop = StopFlag()
    counts = {"ca_sent": 0, "heartbeats": 0, "send_errors": 0}
    sock, peer, key = cfg.sock, cfg.peers[0], cfg.key
    epoch, steps = _handshake(cfg, validator, stop, counts)
    print("etpc node controller: started", file=sys.stderr, flush=True)
    steps = min(steps, parts.signals.steps)
    clock = SampleClock(epoch, plant.Ts, cfg.speed)
    r_all = parts.signals.r
    log = {"u_tilde": np.zeros((steps, plant.m)), "u": np.zeros((steps, plant.m)),
           "ca_sent": np.zeros(steps, bool), "ca_send_ns": np.full(steps, -1, np.int64),
           "d_sc": np.full(steps, -1, np.int64), "z_hat": np.zeros((steps, plant.n + plant.r)),
           "compute_ns": np.zeros(steps, np.int64), "lateness_ns": np.zeros(steps, np.int64),
           "miss": np.zeros(steps, bool)}
    buf = SampleBuffer()
    stop_reason = stopped_by = plant_end = None
    k_done = 0
    slot_ns = int(SLOT * clock.period_ns)
    first = max(0, math.ceil(clock.sample_of(time.monotonic_ns(), CONTROLLER_PHASE)))
    log["miss"][:first] = True          # joined late: those samples had no controller
    # Read (and count) what arrives before the first sample, so that a backlog of datagrams
    # (a flood during the start-up lead) is not all read within that sample's slot.
    validator.window = (first - back, first + 1)
    until = clock.at(first, CONTROLLER_PHASE) - clock.spin_ns - 2_000_000
    while time.monotonic_ns() < until and not stop:
        time.sleep(0.001)
        plant_end = _read(sock, validator, buf, plant_end)
    for k in range(first, steps):
        if stop:
            stopped_by = f"{stop.reason} at sample {k}"
            break
        start = clock.at(k, CONTROLLER_PHASE)
        log["lateness_ns"][k] = clock.wait_until(start)
        validator.window = (k - back, k + 1)
        plant_end = _read(sock, validator, buf, plant_end)
        # Every sample the plant ran gets its control step, as offline, even when the stop
        # packet overtook this node's last sample.
        if plant_end is not None and k >= plant_end:
            stop_reason = f"the plant stopped the run at sample {plant_end}"
            break
        buf.take(k)
        log["z_hat"][k] = controller.z_hat
        t0 = time.monotonic_ns()
        pkt = buf.packet
        if pkt is None:
            u_tilde, u, fired = controller.step(k, None, None, r_all[k])
        else:
            u_tilde, u, fired = controller.step(k, pkt.k, np.array(pkt.payload), r_all[k],
                                                None if pkt.ack < 0 else pkt.ack)
        log["compute_ns"][k] = time.monotonic_ns() - t0
        if fired:
            log["ca_send_ns"][k] = send(sock, peer, pk.encode(pk.CONTROL, k, time.monotonic_ns(),
                                                              u, key=key), counts)
            counts["ca_sent"] += 1
        # every sample, so that delayed control packets never leave the watchdog in silence
        send(sock, peer, pk.encode(pk.HEARTBEAT, k, time.monotonic_ns(), key=key), counts)
        counts["heartbeats"] += 1
        log["u_tilde"][k], log["u"][k], log["ca_sent"][k] = u_tilde, u, fired
        log["d_sc"][k] = -1 if pkt is None else k - pkt.k
        log["miss"][k] = time.monotonic_ns() - start > slot_ns
        k_done = k + 1
    normal_priority()
    counts["sc_disorder"] = buf.disorder
    meta = {"role": "controller", "epoch_ns": epoch, "period_ns": clock.period_ns,
            "steps": k_done, "first": first, "stop_reason": stop_reason,
            "stopped_by": stopped_by, "counts": counts,
            "scheduler": cfg.extra.get("scheduler", "other"),
            "dropped": validator.dropped, "accepted": validator.accepted}
    write_report(cfg.report, meta, arrivals=buf.arrival_array(),
                 **{key_: val[:k_done] for key_, val in log.items()})
    return meta
