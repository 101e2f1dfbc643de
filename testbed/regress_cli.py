"""``etpc testbed regress``: roll-tracking regression of the test-bed against a baseline file.

``etpc testbed regress [SCENARIO ...] --baseline FILE --update [--seeds N] [--set KEY=VALUE]``
calibrates every run once, runs its ensemble and writes the baseline;
``etpc testbed regress [SCENARIO ...] --baseline FILE [--seeds N] [--set ...] [--json]`` runs
the same ensemble on the current code and model, with the baseline's calibrated scenario plus
the ``--set`` changes, and compares (:mod:`testbed.regression`). Exit status 0: nothing
changed beyond noise; 1: a regression; 2: bad input (one line, before any run).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from etpc.cli import CliError, parse_overrides, print_json

__all__ = ["attach", "build_parser", "cmd_regress", "format_rows", "verdict_line"]


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``etpc testbed regress``."""
    from etpc.cli import _Parser
    p = _Parser(prog="etpc testbed regress",
                description="Compare roll tracking on the MuJoCo Hover with a baseline: "
                "ensembles over network seeds and tiny initial jitters, paired by seed, "
                "paired t-tests with Holm's correction at a 1 % family-wise false-alarm rate.")
    p.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                   help="built-in names or TOML paths (default: experiment1 experiment2 "
                   "experiment3; comparing: every run of the baseline)")
    p.add_argument("--baseline", required=True, metavar="FILE", help="baseline JSON file")
    p.add_argument("--update", action="store_true",
                   help="calibrate, run the ensemble and write the baseline")
    p.add_argument("--seeds", type=int, metavar="N",
                   help="network seeds per run (default 8 for --update; comparing: all of "
                   "the baseline's)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="override a scenario key by its dotted name")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_regress)
    return p


def attach(testbed_parser: argparse.ArgumentParser) -> None:
    """Make ``etpc testbed regress ...`` parse with :func:`build_parser` (``testbed`` takes a
    SCENARIO positional, so ``regress`` cannot be an argparse subcommand of it)."""
    regress = build_parser()

    class _WithRegress(type(testbed_parser)):
        def parse_known_args(self, args=None, namespace=None):
            if args and args[0] == "regress":
                return regress.parse_known_args(args[1:], namespace)
            return super().parse_known_args(args, namespace)

    testbed_parser.__class__ = _WithRegress


def _err(exc):
    return CliError(" ".join(str(exc).split()))


def _check_seeds(n, lo=3):
    if n is not None and n < lo:
        raise CliError(f"--seeds: expected a whole number >= {lo}, got {n}")


def _calibrated_runs(names, overrides):
    from etpc.scenario import load_scenario

    from .experiments import check_runs
    from .regression import calibrate
    runs = []
    try:
        for name in names:
            scn = load_scenario(name, overrides)
            for label, vscn, kind in check_runs(scn):
                runs.append((scn["name"], label, kind, calibrate(vscn, kind)))
    except ValueError as exc:            # ScenarioError, TestbedError, ModelError
        raise _err(exc) from None
    return runs


def _write_atomic(path, text):
    tmp = path.with_name(f".{path.name}.{os.getpid()}.part")
    with open(tmp, "x") as fh:
        fh.write(text)
    os.replace(tmp, path)


def _load_baseline(path):
    from .regression import FORMAT
    try:
        data = json.loads(Path(path).read_text())
        keys = {"scenario", "label", "kind", "scn", "metrics", "stable", "model_sha256"}
        ok = (data.get("format") == FORMAT and data["runs"] and data["seeds"]
              and all(keys <= set(run) for run in data["runs"]))
    except (OSError, ValueError, AttributeError, KeyError, TypeError) as exc:
        raise CliError(f"--baseline: cannot read {path}: {' '.join(str(exc).split())}") from None
    if not ok:
        raise CliError(f"--baseline: {path} is not a regression baseline of format {FORMAT} "
                       f"(write one with --update)")
    return data


def _progress(message):
    print(f"regress: {message}", file=sys.stderr, flush=True)


def cmd_regress(args: argparse.Namespace) -> None:
    from .regression import DEFAULT_SCENARIOS
    overrides = parse_overrides(args.overrides)
    _check_seeds(args.seeds)
    path = Path(args.baseline)
    if args.update:
        if not path.parent.is_dir():
            raise CliError(f"--baseline: no folder {str(path.parent)!r} to write {path.name}")
        return _update(args, path, list(args.scenarios) or list(DEFAULT_SCENARIOS), overrides)
    return _compare(args, _load_baseline(path), overrides)


def _update(args, path, names, overrides):
    from .regression import decide, make_baseline
    n = 8 if args.seeds is None else args.seeds
    runs = _calibrated_runs(names, overrides)
    data = make_baseline(runs, range(n), _progress)
    _write_atomic(path, json.dumps(data, separators=(",", ":")) + "\n")
    rows = decide(_baseline_rows(data, n), n, data["jitters"])
    if args.json:
        print_json({"baseline": str(path), "seeds": n, "runs": len(runs),
                    "rows": [_row_json(r) for r in rows]})
        return
    print(f"wrote {path}: {len(runs)} runs x {n} seeds x {data['jitters']} jitters")
    print(format_rows(rows, baseline_only=True))
    print(f"minimum detectable effect (MDE) at N = {n}: the shift of a figure's mean found "
          f"with 80 % probability by a regress run over these {len(rows)} figures")


def _baseline_rows(data, n):
    """Rows with the baseline's own spread (for the MDE table of --update)."""
    import numpy as np

    from .metrics import METRICS
    from .regression import Row, mean_ci, sd_within
    rows = []
    for run in data["runs"]:
        for name in METRICS:
            b = np.array(run["metrics"][name], dtype=float)[:n]
            if np.all(np.isfinite(b)):
                nan = float("nan")
                rows.append(Row(run["scenario"], run["label"], name, mean_ci(b.mean(axis=1)),
                                (nan, nan), nan, nan, nan, sd_within(b), 1.0))
    return rows


def _compare(args, data, overrides):
    from etpc.scenario import ScenarioError, load_raw

    from .model import compile_model
    from .regression import JITTERS, compare_run, decide, ensemble, model_hash
    runs = data["runs"]
    if args.scenarios:
        known = sorted({r["scenario"] for r in runs})
        unknown = [s for s in args.scenarios if s not in known]
        if unknown:
            raise CliError(f"SCENARIO: {unknown[0]!r} is not in the baseline (it has: "
                           f"{', '.join(known)})")
        runs = [r for r in runs if r["scenario"] in args.scenarios]
    n = len(data["seeds"]) if args.seeds is None else args.seeds
    if n > len(data["seeds"]):
        raise CliError(f"--seeds: the baseline has {len(data['seeds'])} seeds, got {n}")
    seeds = data["seeds"][:n]
    cands, notes = [], []
    try:                                 # every run is checked before the first one starts
        for run in runs:
            scn = load_raw(run["scn"], overrides, run["scenario"])
            compile_model(scn["testbed"], scn["plant"]["Ts"])
            cands.append(scn)
    except (ScenarioError, ValueError) as exc:
        raise _err(exc) from None
    rows, unstable = [], []
    for run, scn in zip(runs, cands):
        _progress(f"{run['scenario']} {run['label']}")
        if model_hash(scn["testbed"]) != run["model_sha256"]:
            notes.append(f"{run['scenario']} {run['label']}: the model file differs from the "
                         f"baseline's")
        cand = ensemble(scn, run["kind"], seeds, [data["jitters"]])
        lost = int((~cand["stable"][:, 0]).sum())
        if lost and all(all(s) for s in run["stable"][:n]):
            unstable.append(f"{run['scenario']} {run['label']}: {lost} of {n} members unstable")
        rows += compare_run(run, cand, n)
    decide(rows, n, data.get("jitters", JITTERS))
    changed = bool(unstable) or any(r.changed for r in rows)
    line = verdict_line(rows, unstable, n)
    if args.json:
        print_json({"changed": changed, "seeds": n, "alpha": data["alpha"], "notes": notes,
                    "unstable": unstable, "rows": [_row_json(r) for r in rows],
                    "summary": line})
    else:
        for note in notes:
            print(f"note: {note}")
        print(format_rows(rows))
        print(line)
    if changed:
        raise SystemExit(1)


def _row_json(row):
    from dataclasses import asdict
    return asdict(row)


def _num(v, digits=4):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.{digits}g}"


def format_rows(rows: list, baseline_only: bool = False) -> str:
    """The regress table: one row per figure of every run."""
    from .metrics import METRICS
    head = ["run", "metric", "baseline mean ± CI95"]
    if not baseline_only:
        head += ["now mean ± CI95", "Δ %", "d_z", "MDE %", "p Holm", "verdict"]
    else:
        head += ["MDE %"]
    table = [head]
    for r in rows:
        unit = METRICS[r.metric][0]
        cells = [f"{r.scenario} {r.label}", f"{r.metric}" + (f" [{unit}]" if unit else ""),
                 f"{_num(r.base[0])} ± {_num(r.base[1], 2)}"]
        if baseline_only:
            cells.append(_num(r.mde_rel, 3))
        else:
            cells += [f"{_num(r.now[0])} ± {_num(r.now[1], 2)}", _signed(r.rel),
                      _num(r.dz, 3), _num(r.mde_rel, 3), _num(r.p_holm, 2),
                      "CHANGED" if r.changed else "ok"]
        table.append(cells)
    widths = [max(len(row[i]) for row in table) for i in range(len(head))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip()
                     for row in table)


def _signed(v):
    return "-" if math.isnan(v) else f"{v:+.3g}"


def verdict_line(rows: list, unstable: list[str], n: int) -> str:
    """The last line: what changed, in words."""
    changed = [r for r in rows if r.changed]
    if not changed and not unstable:
        return (f"no regression: none of the {len(rows)} figures moved beyond noise at "
                f"N = {n} seeds (family-wise false-alarm rate 1 %); shifts below the MDE "
                f"column may go unseen")
    parts = list(unstable)
    by_run = {}
    for r in sorted(changed, key=lambda r: -abs(r.dz)):
        by_run.setdefault(f"{r.scenario} {r.label}", []).append(
            f"{r.metric} {_signed(r.rel)} %" if not math.isnan(r.rel) else r.metric)
    parts += [f"{run}: {', '.join(items)}" for run, items in by_run.items()]
    return (f"REGRESSION: {len(changed)} of {len(rows)} figures changed beyond noise at "
            f"N = {n} seeds: " + "; ".join(parts))
