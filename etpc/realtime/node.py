"""What the three nodes share: their configuration, stop flag, handshake constants, reports.

Every node runs a bounded loop: it ends after the scenario's samples, on a stop packet, on
SIGTERM/SIGINT (finishing the current sample), or when nothing arrives for
``handshake_timeout`` before the run starts. At the end it writes its report (``--report``), an
``.npz`` file of per-sample arrays plus one JSON string ``meta`` (counters and events), created
exclusively and renamed into place.
"""

from __future__ import annotations

import contextlib
import copy
import gc
import json
import os
import signal
import socket
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .packets import REASONS

__all__ = ["NodeConfig", "StopFlag", "write_report", "read_report", "send", "LEAD_S",
           "HELLO_PERIOD_S", "SC_PHASE", "CONTROLLER_PHASE", "CA_PHASE", "SLOT",
           "drop_counts", "epoch_from_start", "realtime_priority", "no_gc_pauses",
           "SampleBuffer", "warm_up", "normal_priority"]

# Phases inside a sample period: the plant works at 0, the shim releases sensor packets at
# SC_PHASE, the controller steps at CONTROLLER_PHASE and the shim releases control packets at
# CA_PHASE before the boundary they are due at. Each node's work must end within SLOT periods
# of its start, or the sample counts as a deadline miss.
SC_PHASE = 0.25
CONTROLLER_PHASE = 0.5
CA_PHASE = -0.25
SLOT = 0.25
LEAD_S = 0.3
HELLO_PERIOD_S = 0.02


@dataclass
class NodeConfig:
    """Options of one node (the ``etpc node`` arguments)."""

    sock: socket.socket
    peers: list
    key: bytes | None = None
    speed: float = 1.0
    report: Path | None = None
    handshake_timeout: float = 20.0
    extra: dict = field(default_factory=dict)


class StopFlag:
    """Set by SIGTERM or SIGINT; the node checks it once per sample."""

    def __init__(self):
        self.reason = None
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, self._set)
        _die_with_parent()

    def _set(self, signum, frame):
        self.reason = signal.Signals(signum).name

    def __bool__(self):
        return self.reason is not None


def realtime_priority(priority: int) -> str:
    """Ask for ``SCHED_FIFO`` at ``priority`` (0: leave the scheduler alone).

    Returns the policy in force, ``"fifo"`` or ``"other"`` (not permitted, or not Linux):
    busy-waiting at the default priority breaks down once every core is busy.
    """
    if priority <= 0 or not hasattr(os, "sched_setscheduler"):
        return "other"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, ValueError):
        return "other"
    return "fifo"


def normal_priority() -> None:
    """Back to the default scheduler once the sample loop is over.

    Writing the report and leaving the interpreter take a few hundred ms of CPU; at
    ``SCHED_FIFO`` on a 2-core machine that work would starve the nodes still running (the shim
    and controller serving the plant's last sample), delaying their packets by as much.
    """
    if hasattr(os, "sched_setscheduler") and os.sched_getscheduler(0) != os.SCHED_OTHER:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


@contextlib.contextmanager
def no_gc_pauses():
    """Collect once, then keep the cyclic garbage collector out of the sample loop.

    A collection of the oldest generation takes milliseconds, a quarter of a sample at 4x
    speed; the loops allocate no reference cycles, so reference counting frees everything.
    """
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()
        gc.unfreeze()


def warm_up(parts, plant_sim=None) -> None:
    """Run every compiled rule a node's sample loop calls once, before the clock starts.

    The loop's rules are numba code loaded from its cache at their first call with a given
    signature, which takes up to a good part of a second: paid at sample 0 it would silence the
    node past the watchdog. The controller and the sensor trigger are reset afterwards (a copy
    would not do: it loses the read-only flag of the plant's matrices, which is part of the
    signature); links and plant are exercised on copies. Afterwards ``parts`` and ``plant_sim``
    are as they were.

    Parameters
    ----------
    parts : etpc.runner.RunParts
    plant_sim : LinearPlant or compatible, optional
        The plant node's plant.
    """
    for link in (parts.sc_link, parts.ca_link):
        copy.deepcopy(link).send(0, None)
    y, r = np.zeros(parts.plant.p), parts.signals.r[0]
    parts.sensor_trigger.update(y)
    parts.sensor_trigger.reset()
    parts.controller.step(0, None, None, r)
    parts.controller.step(1, 0, y, r, -1)
    parts.controller.reset()
    if plant_sim is not None:
        sim = copy.deepcopy(plant_sim)
        sim.output()
        sim.advance(np.zeros(parts.plant.m), np.zeros(parts.plant.q))
        sim.check(parts.divergence_bound)


def _die_with_parent():
    """Ask Linux to send SIGTERM when the parent dies, so that no node outlives its launcher."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)          # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def send(sock: socket.socket, addr, data: bytes, counts: dict) -> int:
    """Send one datagram; returns its send time (ns), or -1 when the kernel refused it."""
    t = time.monotonic_ns()
    try:
        sock.sendto(data, addr)
    except OSError:
        counts["send_errors"] = counts.get("send_errors", 0) + 1
        return -1
    return t


def write_report(path: Path | None, meta: dict, **arrays) -> None:
    """Write ``meta`` (JSON) and ``arrays`` to ``path`` (npz) atomically; no path: nothing."""
    if path is None:
        return
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_report(path: Path) -> tuple[dict, dict] | None:
    """(meta, arrays) of a report, or None when the node wrote none."""
    path = Path(path)
    if not path.is_file():
        return None
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if k != "meta"}
        meta = json.loads(str(data["meta"]))
    return meta, arrays


def epoch_from_start(pkt, t_recv: int, shared_clock: bool) -> int:
    """Sample 0 on this node's clock from a start packet (payload[0]: ns from its send).

    On one host every node reads the same ``CLOCK_MONOTONIC``, so the plant's own send time is
    exact; across hosts the clocks are unrelated and the arrival time stands in for it (the
    grid then lags by the one-way latency).
    """
    return (pkt.sent_ns if shared_clock else t_recv) + int(pkt.payload[0])


class SampleBuffer:
    """A node's receiver buffer (Assumption 2) over datagrams read between its samples.

    Packets are offered as they are read and taken at the node's sample k: those with
    timestamps up to k are used (logged in :attr:`arrivals` as timestamp, send time, receive
    time, k) and the newest wins, older ones count as disorder; a timestamp above k (a sender
    ahead of a late receiver) waits for its sample, as offline it could not arrive earlier.

    Examples
    --------
    >>> from etpc.realtime.packets import Packet
    >>> buf = SampleBuffer()
    >>> for k in (3, 2, 5):
    ...     buf.offer(Packet(2, k, 0, -1, (float(k),)), 100 + k)
    >>> buf.take(4); buf.timestamp, buf.disorder, len(buf.pending)
    (3, 1, 1)
    """

    def __init__(self):
        self.pending = []
        self.arrivals = []
        self.packet = None
        self.disorder = 0

    @property
    def timestamp(self) -> int:
        """Timestamp of the packet in use; −1 before the first."""
        return -1 if self.packet is None else self.packet.k

    def offer(self, pkt, t_recv: int) -> None:
        self.pending.append((pkt, t_recv))

    def take(self, k: int) -> None:
        """Use every pending packet with a timestamp up to k."""
        still = []
        for pkt, t in self.pending:
            if pkt.k > k:
                still.append((pkt, t))
                continue
            self.arrivals.append((pkt.k, pkt.sent_ns, t, k))
            if pkt.k > self.timestamp:
                self.packet = pkt
            else:
                self.disorder += 1
        self.pending = still

    def arrival_array(self) -> np.ndarray:
        return np.array(self.arrivals, np.int64).reshape(-1, 4)


def drop_counts(*validators) -> dict:
    """Dropped datagrams by reason, summed over ``validators``."""
    return {r: sum(v.dropped[r] for v in validators) for r in REASONS}
