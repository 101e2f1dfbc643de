"""The ``etpc`` console script: ``simulate``, ``list``, ``sweep`` and ``recover`` here, other
subcommands by extension.

Subcommands of the upper layers (``etpc.design``, ``etpc.testbed``, or another package) come
from the ``etpc.commands`` entry points (:mod:`etpc.plugins`); each module has
``register(subparsers)`` and must not import MuJoCo or cvxpy until its command runs. Bad
arguments and bad scenarios exit with status 2 and one line.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from . import plugins
from .io.csvlog import write_log_csv

__all__ = ["main", "CliError", "add_scenario_args", "add_run_args", "scenario_from_args",
           "print_json", "write_log_csv", "summary_table", "suffixed_path", "run_guarded",
           "check_run_budget", "one_line"]


class CliError(Exception):
    """An error to print as one line and exit with status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise CliError(message if self.prog == "etpc" else f"{self.prog}: {message}")


def add_scenario_args(parser, json_help="print one JSON object"):
    """SCENARIO, --set KEY=VALUE..., --json: shared by every command that runs a scenario."""
    parser.add_argument("scenario", metavar="SCENARIO", help="built-in name or TOML path")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help="override a scenario key by its dotted name")
    parser.add_argument("--json", action="store_true", help=json_help)


def add_run_args(parser):
    """Output options of a command that runs a scenario: ``--log``, ``--mcap``, ``--plot``,
    ``--quiet`` (:mod:`etpc.io.run_options`), which also sets the parser default
    ``observers_for``, a function ``(scn, kind, args) -> observers`` passed to each run."""
    from .io.run_options import add_run_output_args
    parser.add_argument("--log", metavar="PATH.csv", help="write one row per sample")
    add_run_output_args(parser)


def parse_overrides(items):
    out = []
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise CliError(f"--set: expected KEY=VALUE, got {item!r}")
        out.append((key.strip(), value.strip()))
    return out


def scenario_from_args(args):
    """Load and validate the scenario named on the command line (errors become CliError)."""
    from .scenario import ScenarioError, load_scenario
    try:
        return load_scenario(args.scenario, parse_overrides(args.overrides))
    except ScenarioError as exc:
        raise CliError(str(exc)) from None
    # Last line of defence at the command line (the scenario loader names the key itself
    # where it can): bytes that are not text, nesting past Python's stack, huge integers.
    except UnicodeDecodeError as exc:
        raise CliError(f"SCENARIO: {args.scenario}: not UTF-8 text ({exc.reason} at byte "
                       f"{exc.start})") from None
    except RecursionError:
        raise CliError(f"SCENARIO: {args.scenario}: tables or arrays nested too deeply") from None
    except (OverflowError, ValueError) as exc:  # ValueError: an integer of > 4300 digits
        raise CliError(f"SCENARIO: {args.scenario}: a number out of range ({exc})") from None
    except OSError as exc:
        raise CliError(f"SCENARIO: cannot read {args.scenario!r} ({exc.strerror or exc})") \
            from None


def _jsonable(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.bool_):
        return bool(obj)
    raise TypeError(type(obj))


def _finite(obj):
    """JSON has no NaN or infinity: they become null."""
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def print_json(obj):
    """Print ``obj`` as one line of strict JSON (numpy values converted, NaN as null)."""
    print(json.dumps(_finite(json.loads(json.dumps(obj, default=_jsonable))), allow_nan=False))


SUMMARY_FIELDS = ("sc_rate", "ca_rate", "iae", "steady_state_error", "max_abs_error", "stable",
                  "delay_bound_violations")


def violations_after_loss(result) -> int:
    """Delay-bound violations of a run that follow a lost packet (an expected kind).

    A violation is an instant where the receiver's packet, sent at T, is older than h_2
    allows because the sender's next packet is overdue. When that next packet was lost, the
    bound (5), h_2 = N + largest delay, counts N lost packets as N samples; under an event
    trigger the lost packets are further apart than a sample, so such violations are
    expected on a lossy link. Violations with no loss behind them (a delay outside declared
    bounds, an arrival faster than h_1) are the ones to look at.
    """
    log, count = result.log, 0
    for name in ("sc", "ca"):
        k = np.flatnonzero(log[f"violation_{name}"])
        packets = getattr(getattr(result, f"{name}_link", None), "packets", None) \
            if k.size else None  # read only when needed: a run's packets are built on read
        if not packets:
            continue
        stamps = np.array([p.timestamp for p in packets])
        lost = np.array([p.lost for p in packets])
        d = log[f"d_{name}"][k]
        T = np.where(d >= 0, log["k"][k] - d, -1)
        nxt = np.searchsorted(stamps, T, side="right")
        count += int(np.sum(lost[np.minimum(nxt, len(lost) - 1)] & (nxt < len(lost))))
    return count


def summary_table(runs, after_loss=None):
    """Readable table: one row per field, one column per controller kind; ``after_loss``
    (kind -> :func:`violations_after_loss`) explains the delay-bound violations."""
    after_loss = after_loss or {}
    kinds = list(runs)
    rows = [("", *kinds)]
    for key in SUMMARY_FIELDS + ("k_w",):
        cells = []
        for kind in kinds:
            v = runs[kind][key]
            if key.endswith("_rate"):
                cells.append(f"{100 * v:.2f} %")
            elif isinstance(v, float):
                cells.append(f"{v:.6g}")
            elif key == "k_w":
                cells.append(" ".join(f"{x:.4f}" for x in np.ravel(v)))
            elif key == "delay_bound_violations" and after_loss.get(kind):
                lost = after_loss[kind]
                cells.append(f"{v} ({lost} after lost packets: expected)" if lost == v else
                             f"{v} ({lost} after lost packets: expected; {v - lost} not)")
            else:
                cells.append(str(v))
        rows.append((key, *cells))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows)


def runs_json(scn, runs):
    """The JSON shape of every scenario command: one summary, or {scenario, runs}."""
    if len(runs) == 1:
        return next(iter(runs.values()))
    return {"scenario": scn["name"], "runs": runs}


def check_run_budget(scn, extra=(), kinds=None, keep_log=True):
    """Refuse, as a CliError, a run whose estimated memory or time is past the scenario's
    ``run.max_memory`` / ``run.max_wall_time`` (:func:`etpc.budget.check_budget`);
    ``keep_log=False`` for a loop that keeps no per-sample arrays."""
    from .budget import check_budget
    try:
        return check_budget(scn, extra, kinds, keep_log)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def _check_buildable(scn, build):
    """Build every kind before running any: a half-valid scenario never starts."""
    try:
        for kind in scn["controller"]["kind"]:
            build(scn, kind)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def cmd_simulate(args):
    from .io.run_options import check_run_outputs
    from .runner import build_run, simulate_scenario
    scn = scenario_from_args(args)
    check_run_outputs(args, scn["controller"]["kind"])
    # the text table explains delay-bound violations from the packets, so it keeps the log;
    # --json alone keeps only the running totals (memory flat in duration)
    keep_log = bool(args.log) or not args.json
    needs_log = keep_log or bool(getattr(args, "mcap", None) or getattr(args, "plot", None))
    check_run_budget(scn, keep_log=needs_log)
    _check_buildable(scn, build_run)
    observers_for = getattr(args, "observers_for", None)
    runs = {}
    for kind in scn["controller"]["kind"]:
        observers = observers_for(scn, kind, args) if observers_for else ()
        result = simulate_scenario(scn, kind, observers, keep_log=keep_log)
        runs[kind] = result
    finish_runs(args, scn, runs)


def finish_runs(args, scn, results):
    """Print the summaries (the ``--log`` CSVs were written as each run closed)."""
    summaries = {kind: res.summary for kind, res in results.items()}
    paper_k_w = scn["controller"].get("paper_k_w")
    if paper_k_w is not None:
        for s in summaries.values():
            s["paper_k_w"] = paper_k_w
    if args.json:
        print_json(runs_json(scn, summaries))
    else:
        print(f"scenario {scn['name']}: {summaries[next(iter(summaries))]['duration']:.2f} s")
        print(summary_table(summaries, {kind: violations_after_loss(res)
                                        for kind, res in results.items()
                                        if res.summary["delay_bound_violations"]}))


def suffixed_path(path, kind):
    """``out.csv`` -> ``out-proposed.csv``: the file of one kind when a scenario runs several."""
    stem, dot, ext = str(path).rpartition(".")
    return f"{stem}-{kind}.{ext}" if dot else f"{path}-{kind}"


def cmd_list(args):
    import tomllib

    from .scenario import builtin_scenarios
    for name, path in builtin_scenarios().items():
        desc = tomllib.loads(path.read_text()).get("description", "")
        print(f"{name:20s} {desc}")


def build_parser():
    parser = _Parser(prog="etpc", description="Event-triggered predictor-based control with a "
                     "gain-scheduled ESO over impaired networks.")
    from ._version import __version__
    parser.add_argument("--version", action="version", version=f"etpc {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("simulate", help="run a scenario on the linear plant")
    add_scenario_args(p)
    add_run_args(p)
    p.set_defaults(func=cmd_simulate)
    p = sub.add_parser("list", help="list the built-in scenarios")
    p.set_defaults(func=cmd_list)
    from . import sweep_cli
    from .io import recover
    sweep_cli.register(sub)
    recover.register(sub)
    plugins.register_commands(sub)
    return parser


def one_line(message) -> str:
    """``message`` with every character that could break it into lines (or is not
    printable) escaped: an error names a user's key, and the key may hold a newline.

    Examples
    --------
    >>> one_line("unknown key 'a\\nb'")
    "unknown key 'a\\\\nb'"
    """
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in str(message))


def _error(exc):
    print(f"etpc: error: {one_line(exc)}", file=sys.stderr)
    return 2


def _terminate(signum, frame):
    """SIGTERM handler: stop like Ctrl-C, so every file is finalised (exit status 143)."""
    global _terminated
    _terminated = True
    raise KeyboardInterrupt


_terminated = False


def _report_written(args):
    """Say which files the command wrote (stderr when stdout carries --json)."""
    from .io.outputs import written
    stream = sys.stderr if getattr(args, "json", False) else sys.stdout
    for path in written():
        print(f"wrote {path}", file=stream)


def run_guarded(func, args):
    """Run a command; CliError and bad values print one line and return 2, Ctrl-C 130 and
    SIGTERM 143 (after the files of the runs so far are finalised); say what was written."""
    from .io.outputs import reset_written
    global _terminated
    _terminated = False
    reset_written()
    import signal
    import threading
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        status = func(args)
    except CliError as exc:
        return _error(exc)
    except ModuleNotFoundError as exc:  # a command of an extra that is not installed
        message = plugins.missing_extra(getattr(args, "command", None), exc)
        if message is None:
            raise
        return _error(message)
    except KeyboardInterrupt:
        print("etpc: terminated" if _terminated else "etpc: interrupted", file=sys.stderr)
        return 143 if _terminated else 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        _report_written(args)
    return status if isinstance(status, int) else 0


def main(argv=None):
    """Entry point of the ``etpc`` console script."""
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
    except CliError as exc:
        return _error(exc)
    try:
        return run_guarded(args.func, args)
    except BrokenPipeError:  # whoever read stdout went away (`etpc ... | head`): no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + 13  # as if killed by SIGPIPE, like other Unix tools


if __name__ == "__main__":
    sys.exit(main())
