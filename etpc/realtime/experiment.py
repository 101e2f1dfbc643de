"""``etpc testbed SCENARIO --realtime``: one real-time run, its trace scenario and its replay.

:func:`run_realtime` writes the run's scenario (one kind, ``applied_inputs =
"acknowledged"``), starts the three nodes (:mod:`etpc.realtime.launch`), turns their reports
into the trace scenario and the log of the run (:mod:`etpc.realtime.trace`), replays the trace
offline with ``engine`` and adds a ``realtime`` block to the summary. :func:`cmd_realtime` is
the command around it: output folder, ``--log``, ``--mcap``, ``--json``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from etpc.runner import build_run, steps_of
from etpc.scenario import load_scenario
from etpc.toml_dump import write_toml

from . import trace as tr
from .launch import Interrupted, Launch, launch

__all__ = ["RealtimeRun", "run_realtime", "cmd_realtime", "realtime_block", "WALL_SCHEMA"]

_EMPTY = np.zeros((0, 4), np.int64)

WALL_SCHEMA = {
    "title": "etpc.RealtimePacket",
    "description": "wall-clock times of one packet of a real-time run, s after sample 0",
    "type": "object",
    "properties": {
        "timestamp": {"type": "integer", "description": "packet timestamp k"},
        "sent_wall": {"type": ["number", "null"], "description": "sender's send time"},
        "shim_received_wall": {"type": ["number", "null"]},
        "planned_release_wall": {"type": ["number", "null"],
                                 "description": "shim's planned delivery (delay model)"},
        "released_wall": {"type": ["number", "null"], "description": "shim's actual delivery"},
        "received_wall": {"type": ["number", "null"],
                          "description": "when the receiver read it from its socket"},
        "planned_step": {"type": ["integer", "null"], "description": "sample it was due at"},
        "used_step": {"type": ["integer", "null"], "description": "sample its receiver used it"},
        "lost": {"type": "boolean", "description": "dropped by the shim's loss model"},
    },
    "required": ["timestamp", "lost"],
}


@dataclass
class RealtimeRun:
    """What :func:`run_realtime` returns."""

    result: object           # SimResult of the real-time run; summary has the realtime block
    replay: object | None    # SimResult of the offline replay of the trace
    trace_path: Path
    runs: dict               # role -> NodeRun
    interrupted: bool = False


def _report(runs, role):
    rep = runs[role].report
    return (None, None) if rep is None else rep


def run_realtime(scn: dict, kind: str, workdir: Path, engine=None, plant: str = "testbed",
                 speed: float = 1.0, watchdog: float = 0.1, shim_args=(),
                 on_started=None, key: Path | None = None) -> RealtimeRun:
    """Run ``kind`` of ``scn`` in real time and replay its trace offline with ``engine``.

    Parameters
    ----------
    scn : dict
        Validated scenario.
    kind : str
    workdir : Path
        Existing folder for the nodes' scenario, stderr and reports, and ``trace.toml``.
    engine : callable, optional
        ``engine(scn, kind) -> SimResult`` of the offline replay (None: no replay).
    plant : str
        ``etpc.plants`` entry point of the plant node, or ``linear``.
    speed, watchdog : float
        Clock speed-up; the plant's watchdog silence, s.
    shim_args : sequence of str
        Extra ``etpc node shim`` options (``--drop-all``).
    on_started : callable, optional
        Called with ``({role: Popen}, {role: "HOST:PORT"})`` once the nodes are started.
    key : Path, optional
        Shared HMAC-SHA256 key file: every datagram is signed and checked.
    """
    rt_scn = tr.realtime_scenario(scn, kind)
    parts = build_run(rt_scn, kind)
    path = workdir / "scenario.toml"
    write_toml(path, rt_scn, "scenario of a real-time run (etpc testbed --realtime)")
    interrupted = False
    try:
        runs, events = launch(Launch(path, workdir, speed=speed, watchdog=watchdog, plant=plant,
                                     duration=rt_scn["run"]["duration"],
                                     shim_args=list(shim_args), on_started=on_started,
                                     key=key))
    except Interrupted as exc:
        runs, events, interrupted = exc.runs, exc.events, True
    pmeta, plog = _report(runs, "plant")
    if pmeta is None:
        failed = sorted((r for r in runs.values() if r.returncode), key=lambda r: (
            r.ended_at is None, r.ended_at or 0.0)) or [runs["plant"]]
        last = failed[0].stderr.strip().splitlines()
        raise RuntimeError(f"the run did not start: {failed[0].role} node ({failed[0].status})"
                           + (f": {last[-1]}" if last else ""))
    cmeta, clog = _report(runs, "controller")
    smeta, slog = _report(runs, "shim")
    records = slog["records"] if slog is not None else np.zeros((0, 6), np.int64)
    horizon = steps_of(rt_scn)
    ca_sent = clog["ca_sent"] if clog is not None else \
        np.isin(np.arange(horizon), records[records[:, 0] == 1, 1])
    sc_d, sc_lost = tr.link_trace(plog["sc_sent"], clog["arrivals"] if clog is not None
                                  else _EMPTY, horizon, tr.planned_samples(records, 0))
    ca_d, ca_lost = tr.link_trace(ca_sent, plog["arrivals"], horizon,
                                  tr.planned_samples(records, 1))
    sent_full = {name: np.resize(np.append(s, np.zeros(horizon, bool))[:horizon], horizon)
                 for name, s in (("sc", plog["sc_sent"]), ("ca", ca_sent))}
    trace_scn = tr.trace_scenario(rt_scn, {"sc": (sc_d, sc_lost, sent_full["sc"]),
                                           "ca": (ca_d, ca_lost, sent_full["ca"])},
                                  {"sc": parts.sc_link.bounds, "ca": parts.ca_link.bounds})
    trace_path = workdir / "trace.toml"
    write_toml(trace_path, trace_scn, "the delay and loss trace of a real-time run: "
               "`etpc testbed` on it replays the run offline")
    result = tr.realtime_result(parts, trace_scn, plog, clog, ca_sent, pmeta["stop_reason"])
    replay = None
    if engine is not None and not interrupted:
        replay = engine(load_scenario(trace_path), kind)
    result.summary["realtime"] = realtime_block(speed, pmeta, plog, cmeta, clog, smeta,
                                                records, runs, events, result, replay)
    return RealtimeRun(result, replay, trace_path, runs, interrupted)


def realtime_block(speed, pmeta, plog, cmeta, clog, smeta, records, runs, events, result,
                   replay) -> dict:
    """The ``realtime`` block of the summary (keys in docs/realtime.md)."""
    steps = len(plog["y"])
    miss_p = plog["miss"]
    miss_c = np.zeros(steps, bool)
    if clog is not None:
        n = min(steps, len(clog["miss"]))
        miss_c[:n] = clog["miss"][:n]
    empty = dict.fromkeys(("size", "magic", "version", "kind", "hmac", "nonfinite", "window"), 0)
    links = {"sc": tr.link_stats(plog["sc_sent"], clog["arrivals"] if clog is not None
                                 else _EMPTY, records, 0,
                                 cmeta["dropped"] if cmeta else empty),
             "ca": tr.link_stats(result.log["ca_sent"], plog["arrivals"], records, 1,
                                 pmeta["dropped"])}
    block = {
        "speed": speed, "period_ms": pmeta["period_ns"] / 1e6, "samples": steps,
        "planned_samples": pmeta["planned_steps"],
        "deadline_misses": int(np.sum(miss_p | miss_c)),
        "deadline_misses_plant": int(miss_p.sum()), "deadline_misses_controller":
            int(miss_c.sum()),
        "jitter_us": tr.percentiles_us(plog["lateness_ns"]),
        "plant_work_us": tr.percentiles_us(plog["work_ns"]),
        "controller_compute_us": tr.percentiles_us(clog["compute_ns"] if clog is not None
                                                   else []),
        "links": links,
        "malformed": {"plant": pmeta["dropped"], "controller": cmeta["dropped"] if cmeta
                      else None, "shim": smeta["dropped"] if smeta else None},
        "watchdog_events": [e for e in pmeta["events"] if e["event"] == "watchdog"],
        "watchdog_samples": int(plog["watchdog"].sum()),
        "nodes": {role: {"status": r.status, "stopped_by_launcher": r.stopped_by_launcher,
                         "report": r.report is not None,
                         "scheduler": r.report[0].get("scheduler") if r.report else None}
                  for role, r in runs.items()},
        "events": events, "applied_inputs": "acknowledged",
        "replay_max_abs_diff": None, "replay_exact": False,
    }
    if replay is not None:
        n = min(steps, len(replay.log["y_s"]))
        diff = np.abs(result.log["y_s"][:n] - replay.log["y_s"][:n])
        block["replay_max_abs_diff"] = float(diff.max()) if n else 0.0
        block["replay_samples"] = n
        block["replay_exact"] = bool(n == steps == len(replay.log["y_s"]) and not diff.any())
    return block


def _wall_messages(rec, result, pmeta, plog, clog, records, speed):
    """``/realtime/sc`` and ``/realtime/ca``: one message per packet, wall-clock times."""
    epoch = pmeta["epoch_ns"]

    def wall(ns):
        return None if ns is None or ns < 0 else (ns - epoch) / 1e9

    received = {0: {int(r[0]): r for r in (clog["arrivals"] if clog is not None else _EMPTY)},
                1: {int(r[0]): r for r in plog["arrivals"]}}
    senders = {0: plog["sc_send_ns"], 1: clog["ca_send_ns"] if clog is not None else None}
    for row in records:
        which, k, t_shim, planned_step, planned_ns, released_ns = (int(v) for v in row)
        got = received[which].get(k)
        sent = senders[which]
        msg = {"timestamp": k, "sent_wall": wall(int(sent[k])) if sent is not None and
               k < len(sent) else None,
               "shim_received_wall": wall(t_shim), "planned_release_wall": wall(planned_ns),
               "released_wall": wall(released_ns), "received_wall": wall(int(got[2])) if
               got is not None else None, "planned_step": planned_step if planned_step >= 0
               else None, "used_step": int(got[3]) if got is not None else None,
               "lost": planned_step < 0}
        rec.write(("/realtime/sc", "/realtime/ca")[which], max(0, (t_shim - epoch) * speed), msg)


def _record(path, rt_scn, kind, run: RealtimeRun, speed):
    from etpc.io.recording import McapRecorder
    res = run.result
    rec = McapRecorder(path, rt_scn, kind)
    rec.add_topics({"/realtime/sc": WALL_SCHEMA, "/realtime/ca": WALL_SCHEMA})
    parts = build_run(rt_scn, kind)
    rec.on_start(plant_sim=None, controller=res.controller, sc_link=res.sc_link,
                 ca_link=res.ca_link, signals=parts.signals)
    for k in range(len(res.log["k"])):
        rec.on_sample(k, res.log)
    pmeta, plog = run.runs["plant"].report
    _, clog = _report(run.runs, "controller")
    _, slog = _report(run.runs, "shim")
    if slog is not None:
        _wall_messages(rec, res, pmeta, plog, clog, slog["records"], speed)
    rec.on_close(res)


def cmd_realtime(args, scn: dict, engine, plant: str = "testbed", check=None) -> None:
    """``etpc testbed SCENARIO --realtime``: run, save, replay and print (see module doc).

    ``check(scn)``, when given, lists the runs the scenario asks for (it must be one) and
    raises ValueError for a setting that cannot be used.
    """
    from etpc.cli import CliError, finish_runs, write_log_csv
    from etpc.simulate import LOG_COLUMNS

    from .cli import single_kind
    for name in ("video", "snapshot", "plot"):
        if getattr(args, name, None):
            raise CliError(f"--realtime: --{name} does not apply to a real-time run")
    speed = float(args.speed)
    if not 0 < speed <= 100:
        raise CliError(f"--speed: expected a number in (0, 100], got {speed:g}")
    kind = single_kind(scn)
    try:
        if check is not None and len(check(scn)) != 1:
            raise ValueError("--realtime: a real-time run is one run; the scenario lists "
                             f"{len(check(scn))} (variants)")
        rt_scn = tr.realtime_scenario(scn, kind)
        build_run(rt_scn, kind)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    out_dir = Path(args.out) if args.out else \
        Path("out") / f"{scn['name']}-realtime-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}"
    out_dir.mkdir(parents=True, exist_ok=True)
    print(f"outputs: {out_dir}/", file=sys.stderr if args.json else sys.stdout)
    try:
        run = run_realtime(scn, kind, out_dir, engine, plant, speed)
    except RuntimeError as exc:
        raise CliError(str(exc)) from None
    from etpc.io.figures import column_units
    write_log_csv(out_dir / "log-realtime.csv", run.result.log, LOG_COLUMNS, column_units(scn))
    _write_json(out_dir / "summary.json", run.result.summary)
    if getattr(args, "mcap", None):
        _record(args.mcap, rt_scn, kind, run, speed)
    for role, node in run.runs.items():
        lines = [ln for ln in node.stderr.splitlines() if "watchdog" in ln or "error" in ln]
        for line in lines[:5]:
            print(f"[{role}] {line}", file=sys.stderr)
    if run.interrupted:
        raise KeyboardInterrupt
    finish_runs(args, rt_scn, {kind: run.result})
    if not args.json:
        print(format_block(run.result.summary["realtime"], run.trace_path))


def _write_json(path, obj):
    import json
    import os
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(json.dumps(obj, indent=2, default=lambda o: np.asarray(o).tolist()))
    os.replace(tmp, path)


def format_block(block: dict, trace_path) -> str:
    """The ``realtime`` block as a few readable lines."""
    j = block["jitter_us"]
    lines = [f"realtime ({block['speed']:g}x, {block['samples']} samples, trace {trace_path})",
             f"  deadline misses  {block['deadline_misses']} (plant "
             f"{block['deadline_misses_plant']}, controller "
             f"{block['deadline_misses_controller']})",
             f"  sample jitter    p50 {j['p50']:.2f} us, p99 {j['p99']:.2f} us, "
             f"max {j['max']:.1f} us"]
    for name, s in block["links"].items():
        lines.append(f"  {name} packets       sent {s['sent']}, delivered {s['delivered']}, "
                     f"lost {s['lost']}, late {s['late']}, malformed {s['malformed']}, "
                     f"unaccounted {s['unaccounted']}")
    lines.append(f"  watchdog         {len(block['watchdog_events'])} events, "
                 f"{block['watchdog_samples']} samples at zero command")
    for e in block["events"]:
        lines.append(f"  event            t = {e['t_wall']:.2f} s (wall): {e['event']}")
    lines.append(f"  replay           max |roll difference| = {block['replay_max_abs_diff']}"
                 f" ({'exact' if block['replay_exact'] else 'not exact'})")
    return "\n".join(lines)
