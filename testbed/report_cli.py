"""``etpc report`` (read recordings back) and ``etpc figures`` (the paper's figures and tables).

Registered by :func:`etpc.cli.build_parser` through ``register(subparsers)``; mcap and
matplotlib are imported only when a command runs.

Examples
--------
``etpc simulate example2 --mcap run.mcap`` writes ``run-delayfree.mcap``, ``run-nocomp.mcap``
and ``run-proposed.mcap``; ``etpc report run-*.mcap --plot run.png`` prints their summaries
side by side and draws them in one figure. ``etpc figures --out figures`` writes
``figures/report.md`` with Figs. 4-7 (9, 10 with the test-bed) and Tables 1-5.
"""

from __future__ import annotations

__all__ = ["register", "cmd_report", "cmd_figures"]


def register(subparsers):
    """Add the ``report`` and ``figures`` subcommands."""
    p = subparsers.add_parser("report", help="print (and plot) the summary of MCAP recordings")
    p.add_argument("files", metavar="FILE.mcap", nargs="+", help="recordings of etpc runs")
    p.add_argument("--plot", metavar="PATH.png", help="draw every recording in one figure")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_report)
    p = subparsers.add_parser("figures", help="regenerate the paper's figures and tables")
    p.add_argument("--out", metavar="DIR", default="figures",
                   help="output folder (default: figures)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a key of every scenario (e.g. run.duration=10)")
    p.add_argument("--no-testbed", dest="testbed", action="store_false",
                   help="skip Figs. 9-10 and Table 5 (the MuJoCo experiments)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summaries as JSON")
    p.set_defaults(func=cmd_figures)


def _labels(recordings):
    """Variant names, made unique with the file name when two recordings share one."""
    variants = [rec.variant for rec in recordings]
    return [v if variants.count(v) == 1 else f"{v} ({rec.path.stem})"
            for v, rec in zip(variants, recordings)]


def cmd_report(args):
    """Print the summaries of recordings; ``--plot`` draws them in the paper's layout."""
    from etpc.cli import CliError, print_json, runs_json, summary_table
    from etpc.io.recording import read_recording
    recordings = []
    for path in args.files:
        try:
            rec = read_recording(path)
        except ValueError as exc:
            raise CliError(str(exc)) from None
        if rec.summary is None:
            raise CliError(f"{path}: no /run/summary message; not a recording of an etpc run")
        recordings.append(rec)
    labels = _labels(recordings)
    summaries = dict(zip(labels, (rec.summary for rec in recordings)))
    name = recordings[0].metadata.get("scenario", {}).get("name", "")
    if args.plot:
        from etpc.io.figures import display_units, plot_traces
        scale, unit = display_units(recordings[0].scenario_table)
        plot_traces([rec.trace(label) for rec, label in zip(recordings, labels)], args.plot,
                    f"scenario {name}", scale, unit)
    if args.json:
        print_json(runs_json({"name": name}, summaries))
        return
    for rec, label in zip(recordings, labels):
        s = rec.summary
        count = sum(len(v) for v in rec.messages.values())
        state = ", interrupted" if s.get("interrupted") else ""
        print(f"{rec.path}: scenario {name}, {label}, {s['steps']}/{s['planned_steps']} "
              f"samples, {count} messages on {len(rec.messages)} topics{state}")
    print(summary_table(summaries))


def cmd_figures(args):
    """Regenerate the paper's figures and tables into ``--out``."""
    from etpc.cli import CliError, parse_overrides, print_json
    from etpc.scenario import ScenarioError

    from .paper_figures import make_figures
    try:
        result = make_figures(args.out, parse_overrides(args.overrides), args.quiet,
                              include_testbed=args.testbed)
    except (ScenarioError, ValueError) as exc:
        raise CliError(str(exc)) from None
    except OSError as exc:
        raise CliError(f"--out {args.out}: {exc.strerror or exc}") from None
    if args.json:
        print_json(result)
        return
    for fig in result.values():
        status = f"skipped: {fig['skipped']}" if fig["skipped"] else f"{args.out}/{fig['png']}"
        print(f"{fig['paper']:18s} {status}")
    print(f"report: {args.out}/report.md")
