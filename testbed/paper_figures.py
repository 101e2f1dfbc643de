"""``etpc figures``: our counterparts of the paper's Figs. 4-7, 9, 10 and Tables 1-5.

Each figure is a list of runs (scenario, controller kind, overrides) drawn together in the
paper's layout (:func:`etpc.io.figures.plot_traces`); its table puts the transmission rates we
compute beside the paper's printed ones. The paper's numbers (:data:`PAPER_RATES`) are data
for comparison only: nothing here uses them to compute ours.

* Fig. 4 / Table 1: gains (34) (``example1``) vs (35) (``example1-designed``), d = 2 on both
  links.
* Fig. 5 / Table 2: the same two settings with 1 <= d_SC <= 3 (``example1-varying``; the (35)
  run takes the controller and trigger sections of ``example1-designed``).
* Fig. 6 / Table 3: ``example2``: delay-free, no compensation, proposed.
* Fig. 7 / Table 4: ``example2``, proposed, three (σ_u, σ_y) pairs.
* Fig. 9, Fig. 10 / Table 5: the same on the MuJoCo test-bed, through
  ``testbed.experiments.run_experiment(scn) -> {label: SimResult}`` and the scenario
  ``experiment1``; skipped, with a note in ``report.md``, when either is missing.

All runs of one scenario share its seed, hence the same delay and disturbance realisations,
exactly as ``etpc simulate`` runs them.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Run", "Figure", "FIGURES", "PAPER_RATES", "SIGMA_PAIRS", "make_figures",
           "load_run_scenario"]

SIGMA_PAIRS = ((0.001, 1e-6), (0.01, 1e-5), (0.1, 1e-4))  # settings of Tables 4 and 5


def _sigma_label(su, sy):
    return f"σu={su:g}, σy={sy:g}"


# Percent of samples with a transmission, (SC, CA), as printed in the paper.
PAPER_RATES = {
    "Table 1": {"(34)": (98.66, 99.34), "(35)": (92.00, 64.44)},
    "Table 2": {"(34)": (99.11, 97.81), "(35)": (87.52, 63.34)},
    "Table 3": {"delay-free": (17.45, 22.55), "no compensation": (89.43, 72.53),
                "proposed": (17.73, 34.30)},
    "Table 4": dict(zip((_sigma_label(*p) for p in SIGMA_PAIRS),
                        ((23.31, 42.58), (17.60, 32.98), (13.15, 22.31)))),
    "Table 5": dict(zip((_sigma_label(*p) for p in SIGMA_PAIRS),
                        ((10.33, 35.88), (10.16, 17.72), (10.02, 12.11)))),
}


@dataclass(frozen=True)
class Run:
    """One run of a figure.

    Attributes
    ----------
    label : str
        Legend and table row.
    scenario : str
        Built-in scenario name.
    kind : str
        Controller kind.
    overrides : tuple of (dotted key, value)
        Applied before the user's ``--set`` overrides.
    sections_from : str, optional
        Scenario whose ``controller`` and ``trigger`` sections replace this one's.
    """

    label: str
    scenario: str
    kind: str
    overrides: tuple = ()
    sections_from: str | None = None


@dataclass(frozen=True)
class Figure:
    """One figure (file ``name.png``) and, optionally, its table."""

    name: str
    paper: str
    title: str
    runs: tuple
    table: str | None = None
    testbed: bool = False
    notes: str = ""


def _sigma_runs(scenario, extra=()):
    return tuple(Run(_sigma_label(su, sy), scenario, "proposed",
                     (("trigger.sigma_u", su), ("trigger.sigma_y", sy), *extra))
                 for su, sy in SIGMA_PAIRS)


def _comparison_runs(scenario):
    return (Run("delay-free", scenario, "delayfree"), Run("no compensation", scenario, "nocomp"),
            Run("proposed", scenario, "proposed"))


def _figures(experiment1, experiment2):
    return (
        Figure("fig4", "Fig. 4 / Table 1", "Example 1, d_SC = d_CA = 2: settings (34) and (35)",
               (Run("(34)", "example1", "proposed"),
                Run("(35)", "example1-designed", "proposed")), "Table 1"),
        Figure("fig5", "Fig. 5 / Table 2", "Example 1, 1 <= d_SC <= 3, d_CA = 2: (34) and (35)",
               (Run("(34)", "example1-varying", "proposed"),
                Run("(35)", "example1-varying", "proposed",
                    sections_from="example1-designed")), "Table 2"),
        Figure("fig6", "Fig. 6 / Table 3", "Example 2, 1 <= d <= 17 on both links",
               _comparison_runs("example2"), "Table 3"),
        Figure("fig7", "Fig. 7 / Table 4", "Example 2, proposed, three (σu, σy)",
               _sigma_runs("example2"), "Table 4"),
        Figure("fig9", "Fig. 9", "Experiment 1 (MuJoCo test-bed)",
               _comparison_runs(experiment1), None, testbed=True),
        # one (σu, σy) per run: experiment2's own variants list the same pairs
        Figure("fig10", "Fig. 10 / Table 5", "Experiment 2 (MuJoCo test-bed), three (σu, σy)",
               _sigma_runs(experiment2, (("testbed.variants", []),)), "Table 5",
               testbed=True),
    )


FIGURES = _figures("experiment1", "experiment2")


def load_run_scenario(run, user_overrides=()):
    """The validated scenario of ``run`` (its overrides, then the user's), one kind only."""
    from etpc.scenario import find_scenario, load_raw
    raw = tomllib.loads(find_scenario(run.scenario).read_text())
    if run.sections_from:
        donor = tomllib.loads(find_scenario(run.sections_from).read_text())
        raw["controller"] = donor["controller"]
        raw["trigger"] = donor["trigger"]
    overrides = [*run.overrides, ("controller.kind", [run.kind]), *user_overrides]
    return load_raw(raw, overrides, default_name=run.scenario)


def _experiment_runner():
    """``testbed.experiments.run_experiment`` or None when the test-bed is not installed."""
    try:
        from etpc.testbed.experiments import run_experiment
    except ModuleNotFoundError as exc:
        if exc.name and "testbed.experiments".startswith(exc.name):
            return None
        raise
    return run_experiment


def _simulate_linear(scn, kind):
    from etpc.runner import simulate_scenario
    return simulate_scenario(scn, kind)


def _on_testbed(run_experiment):
    def run(scn, kind):
        results = run_experiment(scn)
        return results[kind] if kind in results else next(iter(results.values()))
    return run


@dataclass
class _Done:
    figure: Figure
    summaries: dict = field(default_factory=dict)
    skipped: str = ""


def _table_markdown(done):
    paper = PAPER_RATES[done.figure.table]
    rows = ["| setting | SC % paper | SC % ours | CA % paper | CA % ours | IAE ours | stable |",
            "|---|---:|---:|---:|---:|---:|:---:|"]
    for label, s in done.summaries.items():
        p_sc, p_ca = paper.get(label, (float("nan"), float("nan")))
        stable = "yes" if s["stable"] else "no"
        rows.append(f"| {label} | {p_sc:.2f} | {100 * s['sc_rate']:.2f} | {p_ca:.2f} | "
                    f"{100 * s['ca_rate']:.2f} | {s['iae']:.4g} | {stable} |")
    return "\n".join(rows)


def _write_atomic(path, text):
    from etpc.io.outputs import write_text
    write_text(path, text)


def _report(done_list, overrides):
    cmd = "etpc figures" + "".join(f" --set {k}={v}" for k, v in overrides)
    lines = ["# The paper's figures and tables, regenerated", "",
             f"Produced by `{cmd}`. Each figure shows the controlled output and its set-point "
             "(top), the input applied by the actuator (middle) and every link's transmissions "
             "as tick marks (bottom). Tables give the percentage of samples with a "
             "transmission on each link, the paper's printed value beside ours.", ""]
    for done in done_list:
        fig = done.figure
        lines += [f"## {fig.paper}: {fig.title}", ""]
        if done.skipped:
            lines += [f"Not produced: {done.skipped}", ""]
            continue
        runs = ", ".join(f"{r.label} = `{r.scenario}`"
                         + (f" with the controller/trigger of `{r.sections_from}`"
                            if r.sections_from else "")
                         + f" ({r.kind})" for r in fig.runs)
        lines += [f"![{fig.paper}]({fig.name}.png)", "", f"Runs: {runs}.", ""]
        if fig.table:
            lines += [f"**{fig.table}**", "", _table_markdown(done), ""]
    return "\n".join(lines)


def make_figures(out_dir, overrides=(), quiet=False, experiment_runner=None,
                 experiment_scenarios=("experiment1", "experiment2"), include_testbed=True,
                 dpi=None):
    """Run every figure's scenarios, write the PNGs, ``report.md`` and ``summaries.json``.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created if missing).
    overrides : sequence of (dotted key, value)
        Applied to every scenario after each run's own overrides (e.g. a shorter
        ``run.duration`` for a quick look).
    quiet : bool
        No progress bar.
    experiment_runner : callable, optional
        ``run_experiment(scn) -> {label: SimResult}`` for Figs. 9-10 and Table 5; default
        ``testbed.experiments.run_experiment`` when importable.
    experiment_scenarios : (str, str)
        Scenarios of Fig. 9 and of Fig. 10 / Table 5.
    include_testbed : bool
        False: skip Figs. 9-10 and Table 5 (linear simulations only).
    dpi : int, optional
        PNG resolution (default :data:`etpc.io.figures.DEFAULT_DPI`).

    Returns
    -------
    dict
        Figure name -> {"paper", "png", "table", "skipped", "runs": {label: summary}}.
    """
    from etpc.io.figures import DEFAULT_DPI, plot_traces, signal_units, trace_from_result
    from etpc.io.progress import progress_bar
    from etpc.scenario import ScenarioError
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    overrides = list(overrides)
    runner = None
    if include_testbed:
        runner = experiment_runner if experiment_runner is not None else _experiment_runner()
    figures = _figures(*experiment_scenarios)
    done_list = []
    total = sum(len(f.runs) for f in figures if runner is not None or not f.testbed)
    with progress_bar(total, "figures", quiet, unit="run") as bar:
        for fig in figures:
            done = _Done(fig)
            done_list.append(done)
            if fig.testbed and runner is None:
                done.skipped = ("needs the MuJoCo test-bed (`testbed.experiments.run_experiment`"
                                "), which is not installed in this checkout."
                                if include_testbed else "test-bed figures were not requested.")
                continue
            run_one = _on_testbed(runner) if fig.testbed else _simulate_linear
            try:
                scenarios = [load_run_scenario(run, overrides) for run in fig.runs]
            except ScenarioError as exc:
                if not fig.testbed:
                    raise
                done.skipped = f"the test-bed scenario is not available ({exc})."
                continue
            traces = []
            for run, scn in zip(fig.runs, scenarios):
                result = run_one(scn, run.kind)
                done.summaries[run.label] = result.summary
                traces.append(trace_from_result(run.label, result))
                bar.update(1)
            units = signal_units(scenarios[0])
            plot_traces(traces, out / f"{fig.name}.png", f"{fig.paper}: {fig.title}",
                        units["y_scale"], units["y"], units["u"], dpi or DEFAULT_DPI)
    _write_atomic(out / "report.md", _report(done_list, overrides))
    summary = {d.figure.name: {"paper": d.figure.paper, "table": d.figure.table,
                               "png": None if d.skipped else f"{d.figure.name}.png",
                               "skipped": d.skipped or None, "runs": d.summaries}
               for d in done_list}
    _write_atomic(out / "summaries.json", json.dumps(summary, indent=1))
    return summary
