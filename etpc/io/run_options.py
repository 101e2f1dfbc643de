"""``--mcap``, ``--plot`` and ``--quiet``: output options of every command that runs a scenario.

:func:`etpc.cli.add_run_args` calls :func:`add_run_output_args` (listed in
``etpc.cli.RUN_OPTION_MODULES``), which adds the options and sets the parser default
``observers_for``; the command then passes ``args.observers_for(scn, kind, args)`` to the run
of each controller kind:

* ``--log PATH.csv``: :class:`LogObserver`, one row per sample, written when the run closes
  (also on Ctrl-C or SIGTERM: the samples run so far); several kinds: ``PATH-KIND.csv``;
* ``--mcap PATH.mcap``: :class:`~etpc.io.recording.McapRecorder`; a scenario with several
  kinds writes one file per kind, ``PATH-KIND.mcap`` (as ``--log`` does for CSV);
* ``--plot PATH.png|.pdf|.svg``: one figure with every kind in the paper's layout, drawn once
  the last kind has run (or when a run is interrupted, with the kinds run so far), in the
  extension's format at ``--dpi``; another extension is refused while parsing the arguments;
* a progress bar per run on a terminal, unless ``--quiet``.

This module is light: recording and plotting import mcap and matplotlib when a run starts.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_run_output_args", "add_dpi_arg", "figure_path", "observers_for", "PlotObserver",
           "LogObserver", "check_run_outputs"]


def add_run_output_args(parser):
    """Add ``--mcap``, ``--plot``, ``--quiet`` to ``parser`` and set ``observers_for``."""
    parser.add_argument("--mcap", metavar="PATH.mcap",
                        help="record the run (Foxglove); several kinds: PATH-KIND.mcap each")
    parser.add_argument("--plot", metavar="PATH.png", type=figure_path,
                        help="plot output, control action and transmissions of every kind "
                             "(.png, .pdf or .svg)")
    add_dpi_arg(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(observers_for=observers_for)


def figure_path(value):
    """argparse ``type`` of a figure option: the path, or one line naming the formats."""
    from .figures import check_figure_path
    try:
        return str(check_figure_path(value, "expected"))
    except ValueError as exc:       # argparse prefixes "argument --plot:"
        raise argparse.ArgumentTypeError(str(exc).removeprefix("expected: ")) from None


def _dpi(value):
    try:
        dpi = int(value)
    except ValueError:
        dpi = 0
    if dpi < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value!r}")
    return dpi


def add_dpi_arg(parser):
    """Add ``--dpi`` (PNG resolution of ``--plot``) to ``parser``."""
    from .figures import DEFAULT_DPI
    parser.add_argument("--dpi", type=_dpi, default=DEFAULT_DPI,
                        help=f"resolution of a PNG figure, dots per inch (default {DEFAULT_DPI})")


def check_run_outputs(args, names):
    """Check every file the run options in ``args`` will write for runs ``names`` (kinds or
    labels), before any work; return them as ``{option: [paths]}``.

    ``--log`` and ``--mcap`` write one file per run when there are several,
    ``PATH-NAME.EXT``; a line on stderr says so. Errors are :class:`~etpc.cli.CliError`.
    """
    import sys

    from etpc.cli import CliError, suffixed_path

    from .outputs import OutputError, check_output_file
    names = list(names)
    out, notes = {}, []
    try:
        for option, suffixes in (("log", (".csv",)), ("mcap", (".mcap",)), ("plot", None)):
            path = getattr(args, option, None)
            if not path:
                continue
            check_output_file(path, f"--{option}", suffixes)
            if option == "plot" or len(names) == 1:
                paths = [path]
            else:
                paths = [suffixed_path(path, name) for name in names]
                notes.append(f"etpc: --{option} {path}: one file per run: {', '.join(paths)}")
            out[option] = [check_output_file(p, f"--{option}", suffixes)
                           for p in paths]
    except OutputError as exc:
        raise CliError(str(exc)) from None
    for note in notes:
        print(note, file=sys.stderr)
    return out


def observers_for(scn, kind, args):
    """Observers of the run of ``kind`` that the options in ``args`` ask for.

    Parameters
    ----------
    scn : dict
        The validated scenario; ``scn["controller"]["kind"]`` lists every kind of the command.
    kind : str
    args : argparse.Namespace
        With ``mcap``, ``plot`` and ``quiet`` (missing attributes count as not given).

    Returns
    -------
    list
    """
    from etpc.cli import suffixed_path

    from .progress import ProgressObserver
    kinds = list(scn["controller"]["kind"])
    out = [ProgressObserver(f"{scn['name']} {kind}", getattr(args, "quiet", False))]
    log = getattr(args, "log", None)
    if log:
        out.append(LogObserver(log if len(kinds) == 1 else suffixed_path(log, kind), scn))
    plot = getattr(args, "plot", None)
    if plot:
        collector = getattr(args, "plot_observer", None)
        if collector is None or collector.scenario is not scn:
            collector = PlotObserver(Path(plot), scn, getattr(args, "dpi", None))
            args.plot_observer = collector
        out.append(collector)
    mcap = getattr(args, "mcap", None)
    if mcap:
        from .recording import McapRecorder
        path = mcap if len(kinds) == 1 else suffixed_path(mcap, kind)
        # Last: its on_close may raise the Ctrl-C it held, after the others have closed.
        out.append(McapRecorder(path, scn, kind))
    return out


class LogObserver:
    """Writes a run's ``--log`` CSV (one row per sample) when it closes, interrupted or not.

    Parameters
    ----------
    path : str or Path
    scenario : dict
        The run's validated scenario (for the units in the header).
    """

    # writes the finished result's log; the command runs with keep_log, so the loop need not
    # stop for it every sample
    needs_log = False

    def __init__(self, path, scenario):
        self.path = Path(path)
        self.scenario = scenario

    def on_sample(self, k, log):
        pass

    def on_close(self, result):
        from etpc.cli import write_log_csv
        from etpc.simulate import LOG_COLUMNS

        from .figures import column_units
        write_log_csv(self.path, result.log, LOG_COLUMNS, column_units(self.scenario))


class PlotObserver:
    """Collects the runs of a scenario's kinds and plots them when the last one closes.

    The same object observes every kind's run. An interrupted run (fewer samples than planned
    and no stop reason: Ctrl-C or an exception) draws at once with the kinds run so far.

    Parameters
    ----------
    path : Path
        Output figure (.png, .pdf or .svg).
    scenario : dict
    dpi : int, optional
        PNG resolution (default :data:`etpc.io.figures.DEFAULT_DPI`).
    """

    def __init__(self, path, scenario, dpi=None):
        from .figures import DEFAULT_DPI
        self.path = Path(path)
        self.dpi = dpi or DEFAULT_DPI
        self.scenario = scenario
        self.kinds = list(scenario["controller"]["kind"])
        self.traces = {}
        self._planned = None

    def on_start(self, signals, **_):
        self._planned = signals.steps

    def on_sample(self, k, log):
        pass

    def on_close(self, result):
        from .figures import plot_traces, signal_units, trace_from_result
        self.traces[result.kind] = trace_from_result(result.kind, result)
        interrupted = (self._planned is not None and result.summary["steps"] < self._planned
                       and result.stop_reason is None)
        if interrupted or set(self.kinds) <= set(self.traces):
            units = signal_units(self.scenario)
            plot_traces(self.traces.values(), self.path, f"scenario {self.scenario['name']}",
                        units["y_scale"], units["y"], units["u"], self.dpi)
