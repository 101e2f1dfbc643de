"""``etpc report`` (read recordings back) and ``etpc figures`` (the paper's figures and tables).

Registered by :func:`etpc.cli.build_parser` through ``register(subparsers)``; mcap and
matplotlib are imported only when a command runs.

Examples
--------
``etpc simulate example2 --mcap run.mcap`` writes ``run-delayfree.mcap``, ``run-nocomp.mcap``
and ``run-proposed.mcap``; ``etpc report run-*.mcap --plot run.pdf`` prints one row per file,
grouped by the scenario each file's own metadata names, and draws them in one figure.
``etpc figures --out figures`` writes ``figures/report.md`` with Figs. 4-7 (9, 10 with the
test-bed) and Tables 1-5.
"""

from __future__ import annotations

__all__ = ["register", "cmd_report", "cmd_figures"]


def register(subparsers):
    """Add the ``report`` and ``figures`` subcommands."""
    from etpc.io.run_options import add_dpi_arg, figure_path
    p = subparsers.add_parser("report", help="print (and plot) the summary of MCAP recordings")
    p.add_argument("files", metavar="FILE.mcap", nargs="+", help="recordings of etpc runs")
    p.add_argument("--plot", metavar="PATH.png", type=figure_path,
                   help="draw every recording in one figure (.png, .pdf or .svg)")
    add_dpi_arg(p)
    p.add_argument("--units", choices=("deg", "rad"),
                   help="unit of an angular output in the plot (default: the set-point's)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_report)
    p = subparsers.add_parser("figures", help="regenerate the paper's figures and tables")
    p.add_argument("--out", metavar="DIR", default="figures",
                   help="output folder (default: figures)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a key of every scenario (e.g. run.duration=10)")
    p.add_argument("--no-testbed", dest="testbed", action="store_false",
                   help="skip Figs. 9-10 and Table 5 (the MuJoCo experiments)")
    add_dpi_arg(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summaries as JSON")
    p.set_defaults(func=cmd_figures)


def _scenario_name(rec):
    return rec.metadata.get("scenario", {}).get("name", "") or "?"


def _labels(recordings):
    """Each recording's variant; with the scenario when variants repeat across scenarios, and
    the file name when they still repeat."""
    def unique(names):
        return all(names.count(n) == 1 for n in names)

    labels = [rec.variant for rec in recordings]
    if not unique(labels):
        labels = [f"{_scenario_name(rec)}/{rec.variant}"
                  if len({_scenario_name(r) for r in recordings}) > 1 else rec.variant
                  for rec in recordings]
    return [v if labels.count(v) == 1 else f"{v} ({rec.path.stem})"
            for v, rec in zip(labels, recordings)]


def _file_table(recordings, summaries, labels):
    """One row per file, grouped by scenario, one column per summary field."""
    from etpc.cli import SUMMARY_FIELDS

    def cell(key, v):
        if v is None:
            return "-"
        if key.endswith("_rate"):
            return f"{100 * v:.2f} %"
        return f"{v:.6g}" if isinstance(v, float) else str(v)

    groups = {}
    for rec, summary, label in zip(recordings, summaries, labels):
        groups.setdefault(_scenario_name(rec), []).append((rec, summary, label))
    lines = []
    for name, items in groups.items():
        rows = [("run", "file", *SUMMARY_FIELDS)]
        rows += [(label, rec.path.name, *(cell(k, summary.get(k)) for k in SUMMARY_FIELDS))
                 for rec, summary, label in items]
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        lines += [f"scenario {name}:"]
        lines += ["  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip()
                  for r in rows]
    return "\n".join(lines)


def _interruption(summary):
    """What the report says of a run that did not finish ("" for one that did)."""
    if not summary.get("interrupted"):
        return ""
    if "interrupted_at" in summary:     # recovered: no summary was written, it is computed
        return (f", interrupted at t = {summary['interrupted_at']:g} s (killed; the summary "
                "is that of the recorded samples)")
    return ", interrupted"


def cmd_report(args):
    """Print the summaries of recordings, each labelled from its own metadata; ``--plot``
    draws them in the paper's layout. A recovered recording (``etpc recover``) has no
    summary: it gets the one of its recorded samples (:func:`etpc.io.recover.recorded_summary`).
    """
    from etpc.cli import CliError, print_json, runs_json, summary_table
    from etpc.io.outputs import OutputError, check_output_file
    from etpc.io.recording import read_recording
    from etpc.io.recover import recorded_summary

    if args.plot:               # before any file is read: a bad path costs nothing
        try:
            check_output_file(args.plot, "--plot")
        except OutputError as exc:
            raise CliError(str(exc)) from None
    recordings, summaries = [], []
    for path in args.files:
        try:
            rec = read_recording(path)
            summaries.append(rec.summary if rec.summary is not None else recorded_summary(rec))
        except ValueError as exc:
            raise CliError(str(exc)) from None
        recordings.append(rec)
    labels = _labels(recordings)
    names = list(dict.fromkeys(_scenario_name(rec) for rec in recordings))
    if args.plot:
        from etpc.io.figures import plot_traces, signal_units
        units = signal_units(recordings[0].scenario_table, args.units)
        if any(signal_units(rec.scenario_table, args.units) != units for rec in recordings):
            raise CliError("--plot: the recordings' outputs or inputs have different units; "
                           "plot them separately")
        plot_traces([rec.trace(label) for rec, label in zip(recordings, labels)], args.plot,
                    ("scenario " if len(names) == 1 else "scenarios ") + ", ".join(names),
                    units["y_scale"], units["y"], units["u"], args.dpi)
    if args.json:
        by_name = {name: {label: summary
                          for rec, summary, label in zip(recordings, summaries, labels)
                          if _scenario_name(rec) == name} for name in names}
        print_json(runs_json({"name": names[0]}, by_name[names[0]]) if len(names) == 1
                   else {"scenarios": {name: runs_json({"name": name}, runs)
                                       for name, runs in by_name.items()}})
        return
    for rec, s, label in zip(recordings, summaries, labels):
        count = sum(len(v) for v in rec.messages.values())
        print(f"{rec.path}: scenario {_scenario_name(rec)}, {label}, {s['steps']}/"
              f"{s['planned_steps']} samples, {count} messages on {len(rec.messages)} "
              f"topics{_interruption(s)}")
    if len(recordings) == 1:
        print(summary_table({labels[0]: summaries[0]}))
    else:
        print(_file_table(recordings, summaries, labels))


def cmd_figures(args):
    """Regenerate the paper's figures and tables into ``--out``."""
    from etpc.cli import CliError, parse_overrides, print_json
    from etpc.io.outputs import OutputError, check_output_folder
    from etpc.scenario import ScenarioError

    from .paper_figures import make_figures
    try:
        check_output_folder(args.out, "--out")
    except OutputError as exc:
        raise CliError(str(exc)) from None
    if args.testbed:            # Figs. 9-10 need MuJoCo: say so before Figs. 4-7 are written
        import mujoco  # noqa: F401
    try:
        result = make_figures(args.out, parse_overrides(args.overrides), args.quiet,
                              include_testbed=args.testbed, dpi=args.dpi)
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
