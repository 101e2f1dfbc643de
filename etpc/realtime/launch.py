"""Start the three nodes as child processes on ephemeral loopback ports and supervise them.

The launcher binds the three UDP sockets itself (127.0.0.1, port 0) and hands each child its
socket as an inherited descriptor, so the ports are known before any child starts and no
other process can take them in between. It waits for the plant node to finish the run; when
another node dies first it lets the plant's watchdog act for a grace period, then stops every
node that is left: SIGTERM (each finishes its sample and writes its report), SIGKILL after
``STOP_GRACE_S``. Ctrl-C and SIGTERM of the launcher stop the nodes the same way. Every wait is
bounded.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .node import read_report
from .transport import open_socket

__all__ = ["NodeRun", "Launch", "Interrupted", "launch", "STOP_GRACE_S", "ROLES"]

ROLES = ("shim", "controller", "plant")
STOP_GRACE_S = 3.0
STARTUP_S = 30.0
RT_PRIORITY = 10              # SCHED_FIFO when permitted: see etpc.realtime.node


@dataclass
class NodeRun:
    """How one node ended: exit status (negative: killed by that signal) and its report."""

    role: str
    returncode: int | None
    report: tuple | None
    stderr: str
    ended_at: float | None = None          # launcher clock, s after the start of the run
    stopped_by_launcher: bool = False

    @property
    def status(self) -> str:
        if self.returncode is None:
            return "did not stop"
        if self.returncode < 0:
            return f"killed by {signal.Signals(-self.returncode).name}"
        return "exit 0" if self.returncode == 0 else f"exit {self.returncode}"


@dataclass
class Launch:
    """Options of one launch."""

    scenario_path: Path
    workdir: Path
    speed: float = 1.0
    watchdog: float = 0.1
    plant: str = "testbed"
    duration: float = 1.0
    shim_args: list = field(default_factory=list)
    rt_priority: int = RT_PRIORITY
    key: Path | None = None                # shared HMAC key file for every node
    on_started: object = None              # called with {role: Popen} (fault tests)


def _sigterm_as_interrupt(signum, frame):
    raise KeyboardInterrupt


def launch(opts: Launch) -> tuple[dict, list]:
    """Run the three nodes; returns ({role: NodeRun}, events) once every node has stopped.

    Raises
    ------
    KeyboardInterrupt
        After the nodes are stopped, when the launcher was interrupted (reports are kept).
    """
    socks = {role: open_socket() for role in ROLES}
    addr = {role: f"127.0.0.1:{s.getsockname()[1]}" for role, s in socks.items()}
    common = ["--speed", repr(opts.speed), "--timeout", repr(STARTUP_S), "--rt-priority",
              str(opts.rt_priority), *(["--key", str(opts.key)] if opts.key else [])]
    role_args = {"shim": ["--peer", addr["plant"], "--peer", addr["controller"],
                          *opts.shim_args],
                 "controller": ["--peer", addr["shim"]],
                 "plant": ["--peer", addr["shim"], "--plant", opts.plant,
                           "--watchdog", repr(opts.watchdog)]}
    procs, logs, events = {}, {}, []
    previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    t0 = time.monotonic()
    interrupted = False
    try:
        for role in ROLES:
            fd = socks[role].fileno()
            logs[role] = open(opts.workdir / f"{role}.stderr", "w+")
            cmd = [sys.executable, "-m", "etpc", "node", role, str(opts.scenario_path),
                   "--fd", str(fd), "--report", str(opts.workdir / f"{role}.npz"), *common,
                   *role_args[role]]
            procs[role] = subprocess.Popen(cmd, pass_fds=(fd,), stdin=subprocess.DEVNULL,
                                           stdout=subprocess.DEVNULL, stderr=logs[role])
        for s in socks.values():
            s.close()
        if opts.on_started is not None:
            opts.on_started(procs, addr)
        ended = _supervise(procs, opts, t0, events)
    except KeyboardInterrupt:
        interrupted = True
        events.append({"t_wall": time.monotonic() - t0, "event": "launcher interrupted"})
        ended = {role: (p.poll(), time.monotonic() - t0) for role, p in procs.items()
                 if p.poll() is not None}
    finally:
        signal.signal(signal.SIGTERM, previous)
        stopped = _stop(procs)
        for s in socks.values():
            s.close()
    runs = {}
    for role, p in procs.items():
        logs[role].seek(0)
        text = logs[role].read()
        logs[role].close()
        rc, at = ended.get(role, (p.returncode, None))
        runs[role] = NodeRun(role, rc if rc is not None else p.returncode,
                             read_report(opts.workdir / f"{role}.npz"), text, at,
                             role in stopped)
    if interrupted:
        raise Interrupted(runs, events)
    return runs, events


class Interrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM of the launcher, with what the nodes left behind."""

    def __init__(self, runs, events):
        super().__init__()
        self.runs, self.events = runs, events


def _supervise(procs, opts, t0, events):
    """Poll the children (bounded) until the plant is done, or a death's grace is over."""
    limit = t0 + STARTUP_S + opts.duration / opts.speed * 1.5 + 10.0
    grace = max(0.5, 3 * opts.watchdog / opts.speed)
    ended, failed_at = {}, None
    while time.monotonic() < limit:
        now = time.monotonic()
        for role, p in procs.items():
            rc = p.poll()
            if rc is not None and role not in ended:
                ended[role] = (rc, now - t0)
                if role != "plant" and rc != 0:
                    events.append({"t_wall": now - t0, "event": f"{role} node ended "
                                   f"({NodeRun(role, rc, None, '').status}) before the plant"})
                    failed_at = failed_at or now
        if "plant" in ended:
            if len(ended) == len(procs) or now - t0 - ended["plant"][1] > 1.0:
                break
        if failed_at is not None and now - failed_at > grace:
            break
        time.sleep(0.02)
    else:
        events.append({"t_wall": time.monotonic() - t0, "event": "launcher timeout"})
    return ended


def _stop(procs):
    """SIGTERM every child still running, SIGKILL those that do not stop in time."""
    stopped = set()
    for role, p in procs.items():
        if p.poll() is None:
            stopped.add(role)
            p.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + STOP_GRACE_S
    for p in procs.values():
        try:
            p.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=STOP_GRACE_S)
    return stopped


if os.name != "posix":         # pass_fds and PR_SET_PDEATHSIG are POSIX/Linux
    raise ImportError("etpc.realtime.launch needs a POSIX system")
