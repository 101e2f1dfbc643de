"""``etpc testbed``: run a scenario on the MuJoCo 3-DOF Hover, or identify its roll model.

``etpc testbed SCENARIO [--set KEY=VALUE]... [--json] [--log PATH.csv] [--video PATH.mp4]
[--snapshot PATH.png] [--out DIR]`` prints the summaries of ``etpc simulate`` (one column per
run) and writes them, with per-run tracking figures and logs, into an output folder it names
(default ``out/<scenario>-<UTC time>/``). ``etpc testbed identify [--set ...] [--json]``
identifies the roll model (keys ``ks``, ``A``, ``B``, ``fit``) of experiment1's test-bed.

Light to import: MuJoCo is imported when the command runs.
"""

from __future__ import annotations

import json
import os
import re
import sys
import time
from pathlib import Path

from etpc.cli import (CliError, add_scenario_args, finish_runs, print_json, scenario_from_args,
                      write_log_csv)

__all__ = ["register", "cmd_testbed", "IDENTIFY_SCENARIO"]

IDENTIFY_SCENARIO = "experiment1"


def register(subparsers):
    """Add ``testbed`` to the ``etpc`` parser."""
    p = subparsers.add_parser(
        "testbed", help="run a scenario on the MuJoCo 3-DOF Hover (or: testbed identify)",
        description="Run SCENARIO on the MuJoCo 3-DOF Hover through the same links and "
        "controller as `etpc simulate`; `etpc testbed identify` fits its roll model.")
    add_scenario_args(p)
    p.add_argument("--log", metavar="PATH.csv", help="write one row per sample")
    p.add_argument("--video", metavar="PATH.mp4", help="film the run (offscreen, EGL/OSMesa)")
    p.add_argument("--snapshot", metavar="PATH.png", help="write the last frame as a PNG")
    p.add_argument("--out", metavar="DIR",
                   help="output folder (default: out/<scenario>-<UTC time>)")
    p.set_defaults(func=cmd_testbed)


def _safe(label):
    return re.sub(r"[^A-Za-z0-9_.=,+-]", "-", label)


def _per_run(path, label, several):
    if not several:
        return path
    path = Path(path)
    return path.with_name(f"{path.stem}-{_safe(label)}{path.suffix}")


def _write_json(path, obj):
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(json.dumps(obj, indent=2, default=lambda o: o.tolist()))
    os.replace(tmp, path)


def _observers(args, several):
    """Video/snapshot recorders and the extension hook ``args.observers_for``."""
    from .render import SnapshotRecorder, VideoRecorder
    hook = getattr(args, "observers_for", None)

    def observers_for(scn, label, plant):
        tb, Ts = scn["testbed"], scn["plant"]["Ts"]
        out = []
        if args.video:
            out.append(VideoRecorder(plant, _per_run(args.video, label, several), tb, label, Ts))
        if args.snapshot:
            out.append(SnapshotRecorder(plant, _per_run(args.snapshot, label, several), tb,
                                        label, Ts))
        if hook is not None:
            out += list(hook(scn, label, args, plant))
        return out
    return observers_for


def cmd_testbed(args):
    if args.scenario == "identify":
        return _cmd_identify(args)
    from .experiments import check_runs, run_testbed
    from .metrics import tracking_metrics
    from etpc.simulate import LOG_COLUMNS
    scn = scenario_from_args(args)
    try:
        if args.video or args.snapshot:
            from .render import gl_backend
            gl_backend()                 # before MuJoCo binds an OpenGL platform
        labels = check_runs(scn)
    except ValueError as exc:            # ScenarioError, TestbedError, ModelError
        raise CliError(str(exc)) from None
    several = len(labels) > 1
    out_dir = Path(args.out) if args.out else \
        Path("out") / f"{scn['name']}-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}"
    out_dir.mkdir(parents=True, exist_ok=True)
    print(f"outputs: {out_dir}/", file=sys.stderr if args.json else sys.stdout)
    saved = {}

    def save(label, result):
        Ts = scn["plant"]["Ts"]
        write_log_csv(out_dir / f"log-{_safe(label)}.csv", result.log, LOG_COLUMNS)
        saved[label] = dict(result.summary, tracking=tracking_metrics(result, Ts))
        _write_json(out_dir / "summary.json", {"scenario": scn["name"], "runs": saved}
                    if several else saved[label])

    observers_for = _observers(args, several) if (
        args.video or args.snapshot or getattr(args, "observers_for", None)) else None
    try:
        results = run_testbed(scn, observers_for, on_result=save)
    except ValueError as exc:            # e.g. a renderer that cannot start
        raise CliError(str(exc)) from None
    finish_runs(args, scn, results)


def _cmd_identify(args):
    from .identify import identify
    from .model import TestbedError
    for name in ("log", "video", "snapshot", "out"):
        if getattr(args, name):
            raise CliError(f"testbed identify: --{name} does not apply to identification")
    args.scenario = IDENTIFY_SCENARIO
    scn = scenario_from_args(args)
    try:
        res = identify(scn)
    except TestbedError as exc:
        raise CliError(str(exc)) from None
    if args.json:
        print_json(res)
        return
    print(f"roll model of the test-bed ({IDENTIFY_SCENARIO}'s [testbed] section), open-loop "
          f"multisine, least squares")
    print(f"  K_s   = {res['ks']:.5f} rad/s^2 per V   (mixer aims at {res['model_ks']:.5f}; "
          f"mixer scale {res['mixer_scale']:.5f})")
    print(f"  A     = {_fmt(res['A'])}")
    print(f"  B     = {_fmt(res['B'])}")
    print(f"  fit   = {res['fit']:.2f} %")
    print(f"  motor lag tau = {res['tau']:.4f} s, damping c = {res['c']:.4f} 1/s, "
          f"stiffness kappa = {res['kappa']:.4f} 1/s^2")
    if res["stop_reason"]:
        print(f"  stopped early: {res['stop_reason']}")


def _fmt(matrix):
    return "[" + "; ".join(" ".join(f"{v:.6g}" for v in row) for row in matrix) + "]"
