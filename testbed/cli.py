"""``etpc testbed``: run a scenario on the MuJoCo 3-DOF Hover, or identify its roll model.

``etpc testbed SCENARIO [--set KEY=VALUE]... [--json] [--log PATH.csv] [--video PATH.mp4]
[--snapshot PATH.png] [--out DIR]`` prints the summaries of ``etpc simulate`` (one column per
run) and writes them, with per-run tracking figures and logs, into an output folder it names
(default ``out/<scenario>-<UTC time>/``). ``etpc testbed identify [--set ...] [--json]``
identifies the roll model (keys ``ks``, ``A``, ``B``, ``fit``) of experiment1's test-bed.

Light to import: MuJoCo is imported when the command runs.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import sys
import time
from pathlib import Path

from etpc.cli import (
    CliError,
    add_run_args,
    add_scenario_args,
    finish_runs,
    print_json,
    scenario_from_args,
    suffixed_path,
    write_log_csv,
)

__all__ = ["register", "cmd_testbed", "IDENTIFY_SCENARIO"]

IDENTIFY_SCENARIO = "experiment1"


def register(subparsers):
    """Add ``testbed`` to the ``etpc`` parser."""
    p = subparsers.add_parser(
        "testbed", help="run a scenario on the MuJoCo 3-DOF Hover (or: testbed identify, "
        "testbed regress)",
        description="Run SCENARIO on the MuJoCo 3-DOF Hover through the same links and "
        "controller as `etpc simulate`; `etpc testbed identify` fits its roll model; "
        "`etpc testbed regress --help`: roll-tracking regression against a baseline.")
    add_scenario_args(p)
    add_run_args(p)                      # --log, and --mcap/--plot/--quiet when installed
    p.add_argument("--video", metavar="PATH.mp4", help="film the run (offscreen, EGL/OSMesa)")
    p.add_argument("--snapshot", metavar="PATH.png", help="write the last frame as a PNG")
    p.add_argument("--out", metavar="DIR",
                   help="output folder (default: out/<scenario>-<UTC time>)")
    p.set_defaults(func=cmd_testbed)
    from .regress_cli import attach
    attach(p)                            # etpc testbed regress ...


def _safe(label):
    return re.sub(r"[^A-Za-z0-9_.=,+-]", "-", label)


def _per_run(path, label, several):
    return suffixed_path(path, _safe(label)) if several else path


def _write_json(path, obj):
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(json.dumps(obj, indent=2, default=lambda o: o.tolist()))
    os.replace(tmp, path)


class _Relabelled:
    """A run-option observer (``--mcap``, ``--plot``) that sees a variant's run by its label.

    The options of :mod:`etpc.io.run_options` key runs by ``result.kind``; a variant's run has
    the controller kind there (``proposed`` for each of experiment 2's runs), so its results
    reach them with ``kind`` replaced by the run's label.
    """

    def __init__(self, observer, label):
        self.observer, self.label = observer, label

    def on_start(self, **parts):
        on_start = getattr(self.observer, "on_start", None)
        if on_start is not None:
            on_start(**parts)

    def on_sample(self, k, log):
        self.observer.on_sample(k, log)

    def on_close(self, result):
        self.observer.on_close(dataclasses.replace(result, kind=self.label))


def _observers(args, scn, labels):
    """``observers_for(run scenario, label, plant)``: video/snapshot, then the run options.

    The run options (``args.observers_for(scn, kind, args)`` of :mod:`etpc.io.run_options`)
    get one scenario for every run whose ``controller.kind`` lists the run labels, so that
    ``--mcap`` writes one file per run and ``--plot`` draws them all; they come last (the
    recorder must close last).
    """
    from .render import SnapshotRecorder, VideoRecorder
    options = getattr(args, "observers_for", None)
    several = len(labels) > 1
    kinds = [label for label, _, _ in labels]
    relabel = any(label != kind for label, _, kind in labels)
    shared = dict(scn, controller=dict(scn["controller"], kind=kinds)) if relabel else scn

    def observers_for(run_scn, label, plant):
        tb, Ts = run_scn["testbed"], run_scn["plant"]["Ts"]
        out = []
        if args.video:
            out.append(VideoRecorder(plant, _per_run(args.video, label, several), tb, label, Ts))
        if args.snapshot:
            out.append(SnapshotRecorder(plant, _per_run(args.snapshot, label, several), tb,
                                        label, Ts))
        if options is not None:
            extra = options(shared, label, args)
            out += [_Relabelled(obs, label) for obs in extra] if relabel else list(extra)
        return out
    return observers_for


def cmd_testbed(args):
    if args.scenario == "identify":
        return _cmd_identify(args)
    from etpc.simulate import LOG_COLUMNS

    from .experiments import check_runs, run_experiment
    from .metrics import tracking_metrics
    scn = scenario_from_args(args)
    for option, path, suffix in (("--video", args.video, ".mp4"), ("--snapshot", args.snapshot,
                                                                   ".png")):
        if path and (Path(path).suffix.lower() != suffix or not Path(path).parent.is_dir()):
            raise CliError(f"{option}: expected a {suffix} file in an existing folder, "
                           f"got {path!r}")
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

    observers_for = _observers(args, scn, labels)
    try:
        results = run_experiment(scn, observers_for, on_result=save)
    except ValueError as exc:            # e.g. a renderer that cannot start
        raise CliError(str(exc)) from None
    finish_runs(args, scn, results)


def _cmd_identify(args):
    from .identify import identify
    from .model import TestbedError
    for name in ("log", "video", "snapshot", "out", "mcap", "plot"):
        if getattr(args, name, None):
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
