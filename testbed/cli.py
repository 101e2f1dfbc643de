"""``etpc testbed``: run a scenario on the MuJoCo 3-DOF Hover, or identify its roll model.

``etpc testbed SCENARIO [--set KEY=VALUE]... [--json] [--log PATH.csv] [--video PATH.mp4]
[--snapshot PATH.png] [--out DIR]`` prints the summaries of ``etpc simulate`` (one column per
run) and writes them, with per-run tracking figures, to ``summary.json`` in ``--out DIR``
(default ``out/<scenario>-<UTC time>/``), and each run's CSV log there as ``log-RUN.csv``, or
only to ``--log`` when it is given (the CSV is written once). Every output is checked, and the
run's memory and work (MuJoCo steps, video frames) estimated, before any run starts; each file
is written as its run closes, also on Ctrl-C or SIGTERM. ``etpc testbed identify [--set ...]
[--json]`` identifies the roll model (keys ``ks``, ``A``, ``B``, ``fit``) of experiment1's
test-bed.

Light to import: MuJoCo is imported when the command runs.
"""

from __future__ import annotations

import dataclasses
import json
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
from etpc.io.figures import column_units
from etpc.io.outputs import write_text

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
    p.add_argument("--realtime", action="store_true", help="plant, controller and network "
                   "shim as processes over UDP in wall-clock time, replayed offline after")
    p.add_argument("--speed", type=float, default=1.0, metavar="F",
                   help="--realtime: run the clock F times faster than real time")
    p.set_defaults(func=cmd_testbed)
    from etpc.budget import register_engine_costs
    register_engine_costs("testbed", lambda scn, kind: testbed_costs([(None, scn, kind)]))
    from .regress_cli import attach
    attach(p)                            # etpc testbed regress ...


def _safe(label):
    return re.sub(r"[^A-Za-z0-9_.=,+-]", "-", label)


def _per_run(path, label, several):
    return suffixed_path(path, _safe(label)) if several else path


def _write_json(path, obj):
    write_text(path, json.dumps(obj, indent=2, default=lambda o: o.tolist()))


class _Relabelled:
    """A run-option observer (``--mcap``, ``--plot``) that sees a variant's run by its label.

    The options of :mod:`etpc.io.run_options` key runs by ``result.kind``; a variant's run has
    the controller kind there (``proposed`` for each of experiment 2's runs), so its results
    reach them with ``kind`` replaced by the run's label.
    """

    def __init__(self, observer, label):
        self.observer, self.label = observer, label
        self.needs_log = getattr(observer, "needs_log", True)

    def on_start(self, **parts):
        on_start = getattr(self.observer, "on_start", None)
        if on_start is not None:
            on_start(**parts)

    def on_sample(self, k, log):
        self.observer.on_sample(k, log)

    def on_close(self, result):
        self.observer.on_close(dataclasses.replace(result, kind=self.label))


def _observers(args, scn, labels, summaries):
    """``observers_for(run scenario, label, plant)``: video/snapshot, then the run options.

    The run options (``args.observers_for(scn, kind, args)`` of :mod:`etpc.io.run_options`)
    get one scenario for every run whose ``controller.kind`` lists the run labels, so that
    ``--mcap`` writes one file per run and ``--plot`` draws them all; each MCAP file records
    its own run's scenario. They come last (the recorder must close last).
    """
    from etpc.io.recording import McapRecorder

    from .render import SnapshotRecorder, VideoRecorder
    options = getattr(args, "observers_for", None)
    several = len(labels) > 1
    kinds = [label for label, _, _ in labels]
    relabel = any(label != kind for label, _, kind in labels)
    shared = dict(scn, controller=dict(scn["controller"], kind=kinds)) if relabel else scn

    def observers_for(run_scn, label, plant):
        tb, Ts = run_scn["testbed"], run_scn["plant"]["Ts"]
        out = [summaries.observer(label)]
        if args.video:
            out.append(VideoRecorder(plant, _per_run(args.video, label, several), tb, label, Ts))
        if args.snapshot:
            out.append(SnapshotRecorder(plant, _per_run(args.snapshot, label, several), tb,
                                        label, Ts))
        if options is not None:
            extra = options(shared, label, args)
            if relabel:
                for obs in extra:   # a file keeps its own run's scenario (etpc report rebuilds
                    if isinstance(obs, McapRecorder):   # the run of a recovered file from it)
                        obs.scenario = run_scn
                extra = [_Relabelled(obs, label) for obs in extra]
            out += extra
        return out
    return observers_for


#: Seconds per MuJoCo step of the hover scene (about 2 µs measured; margin for load).
PHYSICS_STEP_SECONDS = 4e-6
#: Seconds to render and encode one 640 x 480 frame (about 100 fps measured), per pixel.
FRAME_SECONDS_PER_PIXEL = 1.0 / 100 / (640 * 480)


def testbed_costs(runs, video=False, snapshot=False):
    """:class:`etpc.budget.Cost` terms of the test-bed runs ``[(label, scenario, kind)]``:
    MuJoCo steps (``testbed.physics_timestep``) and rendered frames (``testbed.video_*``)."""
    from etpc.budget import Cost
    out = []
    for _, vscn, _kind in runs:
        tb, Ts = vscn["testbed"], vscn["plant"]["Ts"]
        steps = max(1, round(vscn["run"]["duration"] / Ts))
        physics = steps * max(1, round(Ts / tb["physics_timestep"]))
        out.append(Cost("testbed.physics_timestep", 0.0, physics * PHYSICS_STEP_SECONDS,
                        f"{physics:.3g} MuJoCo steps"))
        if video or snapshot:
            w, h = tb["video_width"], tb["video_height"]
            frames = vscn["run"]["duration"] * tb["video_fps"] if video else 1
            key = "testbed.video_width" if w >= h else "testbed.video_height"
            # an RGB frame, the OpenGL buffers (RGBA + depth) and the encoder's copy
            out.append(Cost(key, 16.0 * w * h, frames * w * h * FRAME_SECONDS_PER_PIXEL,
                            f"{frames:.3g} frames of {w} x {h} px"))
    return out


def _check_models(runs):
    """A ``testbed.model`` that is a folder is refused before MuJoCo (whose message about it
    spans lines) sees it; a missing file gets MuJoCo's own message."""
    for _, vscn, _kind in runs:
        model = vscn["testbed"]["model"]
        if model and Path(model).is_dir():
            raise CliError(f"testbed.model: {model!r} is a folder; expected an MJCF (.xml) file")


def _check_outputs(args, labels):
    """Every file and the folder the command will write, checked before any work."""
    from etpc.io.outputs import OutputError, check_output_file, check_output_folder
    from etpc.io.run_options import check_run_outputs
    names = [label for label, _, _ in labels]
    try:
        if args.out:
            check_output_folder(args.out, "--out")
        for option, path, suffix in (("--video", args.video, ".mp4"),
                                     ("--snapshot", args.snapshot, ".png")):
            if path:
                for p in ([path] if len(names) == 1 else
                          [_per_run(path, n, True) for n in names]):
                    check_output_file(p, option, (suffix,))
    except OutputError as exc:
        raise CliError(str(exc)) from None
    check_run_outputs(args, names)


class _SummaryWriter:
    """Observer writing ``summary.json`` (and the per-run CSV unless ``--log`` names it) in
    the output folder as each run closes, interrupted or not."""

    def __init__(self, out_dir, scn, several, write_log):
        self.out_dir, self.scn, self.several, self.write_log = out_dir, scn, several, write_log
        self.saved = {}

    def observer(self, label):
        """The closed-loop observer of run ``label``."""
        return _RunSaver(self, label)

    def save(self, label, result):
        from etpc.simulate import LOG_COLUMNS

        from .metrics import tracking_metrics
        Ts = self.scn["plant"]["Ts"]
        if self.write_log:
            write_log_csv(self.out_dir / f"log-{_safe(label)}.csv", result.log, LOG_COLUMNS,
                          column_units(self.scn))
        self.saved[label] = dict(result.summary, tracking=tracking_metrics(result, Ts))
        _write_json(self.out_dir / "summary.json", {"scenario": self.scn["name"],
                                                    "runs": self.saved}
                    if self.several else self.saved[label])


@dataclasses.dataclass
class _RunSaver:
    writer: _SummaryWriter
    label: str
    # reads the finished result only (the run keeps its log: keep_log), so the compiled
    # test-bed loop need not stop for it every sample
    needs_log = False

    def on_sample(self, k, log):
        pass

    def on_close(self, result):
        self.writer.save(self.label, result)


def cmd_testbed(args):
    if args.scenario == "identify":
        return _cmd_identify(args)
    from etpc.cli import check_run_budget
    from etpc.io.outputs import output_folder

    from .experiments import check_runs, run_experiment, run_labels
    scn = scenario_from_args(args)
    try:
        labels = run_labels(scn)
    except ValueError as exc:            # a bad variant
        raise CliError(str(exc)) from None
    _check_outputs(args, labels)
    _check_models(labels)
    for _, vscn, kind in labels:
        check_run_budget(vscn, testbed_costs([(None, vscn, kind)], bool(args.video),
                                             bool(args.snapshot)), kinds=[kind])
    if args.realtime:                    # the three nodes as child processes: etpc.realtime
        from etpc.realtime.experiment import cmd_realtime

        from .experiments import simulate_testbed
        return cmd_realtime(args, scn, simulate_testbed, check=check_runs)
    if args.speed != 1.0:
        raise CliError("--speed: applies to --realtime runs only")
    try:
        if args.video or args.snapshot:
            from .render import gl_backend
            gl_backend()                 # before MuJoCo binds an OpenGL platform
        else:
            from .model import import_headless
            import_headless()            # nothing renders: no OpenGL library to load
        labels = check_runs(scn)
    except ValueError as exc:            # ScenarioError, TestbedError, ModelError
        raise CliError(str(exc)) from None
    several = len(labels) > 1
    out_dir = Path(args.out) if args.out else \
        Path("out") / f"{scn['name']}-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}"
    where = "" if args.out else " (name it with --out DIR)"
    print(f"outputs: {out_dir}/{where}", file=sys.stderr if args.json else sys.stdout)
    summaries = _SummaryWriter(out_dir, scn, several, write_log=not args.log)
    observers_for = _observers(args, scn, labels, summaries)
    with output_folder(out_dir):
        try:
            results = run_experiment(scn, observers_for)
        except ValueError as exc:            # e.g. a renderer that cannot start
            raise CliError(str(exc)) from None
    finish_runs(args, scn, results)


def _cmd_identify(args):
    from etpc.cli import check_run_budget

    from .identify import identify
    from .model import TestbedError
    for name in ("log", "video", "snapshot", "out", "mcap", "plot"):
        if getattr(args, name, None):
            raise CliError(f"testbed identify: --{name} does not apply to identification")
    args.scenario = IDENTIFY_SCENARIO
    scn = scenario_from_args(args)
    _check_models([(None, scn, None)])
    check_run_budget(scn, testbed_costs([(None, scn, None)]), kinds=["delayfree"])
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
