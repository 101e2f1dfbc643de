"""The ``etpc`` console script: ``simulate``, ``list`` and ``sweep`` here, other subcommands by
extension.

Subcommands of the upper layers (``etpc.design``, ``etpc.testbed``, or another package) come
from the ``etpc.commands`` entry points (:mod:`etpc.plugins`); each module has
``register(subparsers)`` and must not import MuJoCo or cvxpy until its command runs. Bad
arguments and bad scenarios exit with status 2 and one line.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys

import numpy as np

from . import plugins

__all__ = ["main", "CliError", "add_scenario_args", "add_run_args", "scenario_from_args",
           "print_json", "write_log_csv", "summary_table", "suffixed_path", "run_guarded"]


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


def _columns(log, key):
    val = log[key]
    if val.ndim == 1:
        return [key], [val]
    if val.shape[1] == 1:
        return [key], [val[:, 0]]
    return [f"{key}[{i}]" for i in range(val.shape[1])], list(val.T)


def write_log_csv(path, log, columns):
    """One row per sample; vector signals get one column per entry (``y_s[0]``, ...)."""
    names, cols = [], []
    for key in columns:
        n, c = _columns(log, key)
        names += n
        cols += c
    tmp = f"{path}.part"
    with open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(names)
        for row in zip(*cols):
            writer.writerow([int(v) if isinstance(v, (np.bool_, bool)) else
                             (v.item() if hasattr(v, "item") else v) for v in row])
    import os
    os.replace(tmp, path)


SUMMARY_FIELDS = ("sc_rate", "ca_rate", "iae", "steady_state_error", "max_abs_error", "stable",
                  "delay_bound_violations")


def summary_table(runs):
    """Readable table: one row per field, one column per controller kind."""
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


def _check_buildable(scn, build):
    """Build every kind before running any: a half-valid scenario never starts."""
    try:
        for kind in scn["controller"]["kind"]:
            build(scn, kind)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def cmd_simulate(args):
    from .runner import build_run, simulate_scenario
    scn = scenario_from_args(args)
    _check_buildable(scn, build_run)
    observers_for = getattr(args, "observers_for", None)
    runs = {}
    for kind in scn["controller"]["kind"]:
        observers = observers_for(scn, kind, args) if observers_for else ()
        result = simulate_scenario(scn, kind, observers, keep_log=bool(args.log))
        runs[kind] = result
    finish_runs(args, scn, runs)


def finish_runs(args, scn, results):
    """Print the summaries and write the ``--log`` CSV (one file per kind when several)."""
    from .simulate import LOG_COLUMNS
    summaries = {kind: res.summary for kind, res in results.items()}
    paper_k_w = scn["controller"].get("paper_k_w")
    if paper_k_w is not None:
        for s in summaries.values():
            s["paper_k_w"] = paper_k_w
    if args.log:
        for kind, res in results.items():
            path = args.log if len(results) == 1 else suffixed_path(args.log, kind)
            write_log_csv(path, res.log, LOG_COLUMNS)
    if args.json:
        print_json(runs_json(scn, summaries))
    else:
        print(f"scenario {scn['name']}: {summaries[next(iter(summaries))]['duration']:.2f} s")
        print(summary_table(summaries))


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
    sweep_cli.register(sub)
    for module in plugins.modules("etpc.commands"):
        module.register(sub)
    return parser


def run_guarded(func, args):
    """Run a command; CliError and bad values print one line and return 2."""
    try:
        func(args)
    except CliError as exc:
        print(f"etpc: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("etpc: interrupted", file=sys.stderr)
        return 130
    return 0


def main(argv=None):
    """Entry point of the ``etpc`` console script."""
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
    except CliError as exc:
        print(f"etpc: error: {exc}", file=sys.stderr)
        return 2
    return run_guarded(args.func, args)


if __name__ == "__main__":
    sys.exit(main())
