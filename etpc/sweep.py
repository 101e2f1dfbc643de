"""Monte-Carlo sweeps: every grid point × seed, run in batches of seeds, streamed to CSV.

A sweep is a :class:`SweepPlan`: a scenario, a grid of scenario keys (``--grid KEY=V1,V2``, the
cartesian product of all grids) and a range of seeds. It is cut into :class:`Task` s, one per
grid point and chunk of ``batch_size`` seeds; a task runs every controller kind of its scenario
for its seeds (one batched simulation per kind, :func:`etpc.batch.simulate_seeds`, or the
MuJoCo test-bed run by run) and returns one row per (seed, kind). A task is a pure function of
its scenario and seeds, and a batched run does not depend on the other seeds of its batch, so a
row is the same whether it was computed serially, on local workers or on a cluster. The default
engine, ``"scalar"``, runs ``etpc simulate`` seed by seed; ``"batch"`` (``--batched``) runs the
seeds of a task in one call of the same compiled loop (:mod:`etpc.kernel`), so both engines'
rows equal ``etpc simulate``'s figures bit for bit.

Rows (:func:`row_columns`): the grid keys by their dotted names (the values as written on the
command line), ``run.seed``, ``controller``, every summary field of ``etpc simulate`` and
``error`` (empty, or the message of the exception that stopped that run: a failing run becomes
a row, not a lost sweep). :func:`run_sweep` appends them to ``DIR/runs.csv`` as tasks complete,
so a sweep stopped halfway keeps its finished rows and ``--resume`` runs only the unfinished
tasks; at the end ``runs.csv`` is rewritten in plan order (so a resumed sweep produces the same
file) and ``DIR/summary.csv`` gets, per grid point and kind, the mean, std, min, max, 5th and
95th percentiles of ``sc_rate``, ``ca_rate`` and ``iae`` over the runs without error, and the
fraction of them that stayed stable.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .io.outputs import open_append, write_text

__all__ = ["SUMMARY_KEYS", "STAT_KEYS", "STATS", "ENGINES", "parse_grid", "SweepPlan", "Task",
           "run_task", "row_columns", "run_sweep", "summarize_rows", "summary_columns",
           "summary_table", "SweepError", "testbed_simulator", "testbed_batch_simulator"]

#: The fields of ``etpc simulate --json`` for one kind (:func:`etpc.simulate.summary`, then
#: ``paper_k_w``, which the CLI adds when the scenario gives it); the rows' result columns.
SUMMARY_KEYS = ("steps", "duration", "sc_rate", "ca_rate", "sc_transmissions",
                "ca_transmissions", "iae", "steady_state_error", "max_abs_error", "stable",
                "stop_reason", "k_w", "k_w_auto", "k_w_condition", "delay_bound_violations",
                "sc_violations", "ca_violations", "sc_lost", "ca_lost", "sc_disorder",
                "ca_disorder", "sc_bounds", "ca_bounds", "paper_k_w")
STAT_KEYS = ("sc_rate", "ca_rate", "iae")
#: What runs the tasks: the linear loop for a batch of seeds, the same seed by seed, or the
#: MuJoCo test-bed (batched, :func:`etpc.testbed.batch.simulate_testbed_batch`). The linear
#: engines give the same rows, bit for bit.
ENGINES = ("batch", "scalar", "testbed")
STATS = ("mean", "std", "min", "max", "p5", "p95")
_FILES = ("runs.csv", "summary.csv", "sweep.json")


class SweepError(ValueError):
    """A sweep that cannot start (bad grid, mismatching --resume); the message says why."""


def _split_top_level(text):
    """Split on commas outside brackets, braces and quotes: ``[1,3],[2,5]`` has two values."""
    parts, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def parse_grid(items):
    """``["KEY=V1,V2", ...]`` -> ``[(KEY, (V1, V2)), ...]`` (values kept as written).

    Examples
    --------
    >>> parse_grid(["trigger.sigma_u=0.001,0.01", "network.sc.delay=[1,3],[1,5]"])
    [('trigger.sigma_u', ('0.001', '0.01')), ('network.sc.delay', ('[1,3]', '[1,5]'))]
    """
    grid = []
    for item in items:
        key, sep, values = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SweepError(f"--grid: expected KEY=V1,V2,..., got {item!r}")
        vals = tuple(_split_top_level(values))
        if any(not v for v in vals):
            raise SweepError(f"--grid {key}: empty value in {values!r}")
        if len(set(vals)) != len(vals):
            raise SweepError(f"--grid {key}: repeated value in {values!r}")
        if key in dict(grid) or key == "run.seed":
            raise SweepError(f"--grid {key}: " + ("seeds come from --seeds and --seed-start"
                                                  if key == "run.seed" else "given twice"))
        grid.append((key, vals))
    return grid


@dataclass(frozen=True)
class Task:
    """Seeds of one grid point: ``run_task(task)`` returns their rows."""

    point: tuple          # ((dotted key, value text), ...)
    scenario: dict        # validated, with the point's overrides
    seeds: tuple
    engine: str = "scalar"


@dataclass(frozen=True)
class SweepPlan:
    """What a sweep runs.

    Parameters
    ----------
    scenario : str
        Built-in name or TOML path.
    overrides : sequence of (str, str)
        ``--set`` overrides applied to every run.
    grid : sequence of (str, tuple of str)
        From :func:`parse_grid`; grid points are the cartesian product, first key slowest.
    seeds : sequence of int
    engine : {"batch", "scalar", "testbed"}
        What runs a task (:data:`ENGINES`).
    batch_size : int
        Seeds per task.
    """

    scenario: str
    overrides: tuple
    grid: tuple
    seeds: tuple
    engine: str = "scalar"
    batch_size: int = 100

    def __post_init__(self):
        if self.engine not in ENGINES:
            raise SweepError(f"engine: expected one of {', '.join(ENGINES)}, got {self.engine!r}")
        if not self.seeds:
            raise SweepError("--seeds: expected at least 1 seed")
        if self.batch_size < 1:
            raise SweepError(f"--batch-size: expected a whole number >= 1, got {self.batch_size}")

    @property
    def keys(self):
        return tuple(key for key, _ in self.grid)

    def points(self):
        """Every grid point as ((key, value), ...), in plan order."""
        combos = itertools.product(*(values for _, values in self.grid))
        return [tuple(zip(self.keys, combo)) for combo in combos]

    def scenarios(self):
        """The validated scenario of every grid point (raises ScenarioError on a bad value)."""
        from .scenario import load_scenario
        return [load_scenario(self.scenario, list(self.overrides) + list(point))
                for point in self.points()]

    def tasks(self, scenarios):
        out = []
        for point, scn in zip(self.points(), scenarios):
            for i in range(0, len(self.seeds), self.batch_size):
                out.append(Task(point, scn, tuple(self.seeds[i:i + self.batch_size]),
                                self.engine))
        return out

    def spec(self):
        """What must match for ``--resume`` (the JSON of ``sweep.json``); not the batch size,
        which does not change any row."""
        return {"scenario": self.scenario, "overrides": [list(o) for o in self.overrides],
                "grid": [[k, list(v)] for k, v in self.grid], "seeds": list(self.seeds),
                "engine": self.engine}


def row_columns(keys):
    """Column names of ``runs.csv`` for grid ``keys``."""
    return [*keys, "run.seed", "controller", *SUMMARY_KEYS, "error"]


def testbed_simulator():
    """``simulate(scn, kind) -> SimResult`` on the MuJoCo test-bed (the ``testbed`` entry point
    of ``etpc.engines``, :mod:`etpc.plugins`), or None when the test-bed is not installed.

    A scenario's ``testbed.variants`` are not expanded: the sweep's grid plays that role.
    """
    from . import plugins
    return plugins.engine("testbed")


def testbed_batch_simulator():
    """``simulate(scenarios, kind) -> [SimResult]`` on batched MuJoCo Hovers (the
    ``testbed_batch`` entry point of ``etpc.engines``), or None without the test-bed."""
    from . import plugins
    return plugins.engine("testbed_batch")


def _summary_only(scn, kind):
    from .runner import simulate_scenario
    return simulate_scenario(scn, kind, keep_log=False)


def _no_testbed(scn, kind):
    raise RuntimeError("the test-bed is not installed")


def _row(task, seed, kind, summary=None, error=""):
    row = {**dict(task.point), "run.seed": seed, "controller": kind, "error": error}
    if summary is not None:
        row.update({key: summary.get(key) for key in SUMMARY_KEYS})
        row["paper_k_w"] = task.scenario["controller"].get("paper_k_w")
    return row


def _error(exc):
    return f"{type(exc).__name__}: {exc}".replace("\n", " ")


def run_task(task):
    """Rows of one task: for each kind, for each seed (an error becomes that run's row).

    With the ``batch`` engine a kind runs as one batch (:func:`etpc.batch.simulate_seeds`), with
    ``testbed`` as one batch of Hovers (the ``testbed_batch`` engine,
    :func:`etpc.testbed.batch.simulate_testbed_batch`); if the batch fails, its seeds run one
    by one so that only the failing runs carry the error.
    """
    from .batch import simulate_seeds, with_seed
    scn = task.scenario
    rows = []
    for kind in scn["controller"]["kind"]:
        if task.engine == "scalar":
            simulate = _summary_only
        else:
            batched = (testbed_batch_simulator() if task.engine == "testbed" else
                       lambda scns, kind: simulate_seeds(scn, kind, task.seeds))
            try:
                if batched is None:
                    raise RuntimeError("the test-bed is not installed")
                results = batched([with_seed(scn, s) for s in task.seeds], kind)
                rows += [_row(task, s, kind, r.summary) for s, r in zip(task.seeds, results)]
                continue
            except Exception:  # rerun seed by seed to attribute the error
                simulate = ((testbed_simulator() or _no_testbed) if task.engine == "testbed"
                            else _summary_only)
        for seed in task.seeds:
            try:
                rows.append(_row(task, seed, kind, simulate(with_seed(scn, seed), kind).summary))
            except Exception as exc:  # a failing run becomes a row
                rows.append(_row(task, seed, kind, error=_error(exc)))
    return rows


# --- CSV ---------------------------------------------------------------------------------------

def _cell(value):
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (list, tuple, np.ndarray)):
        return json.dumps(np.asarray(value).tolist())
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def _key(point, seed, kind):
    """Identity of a run: (grid values as text, seed, kind), all strings as in the CSV."""
    return tuple(v for _, v in point), str(seed), kind


def _row_key(row, keys):
    return _key([(k, row[k]) for k in keys], row["run.seed"], row["controller"])


def _text(row, columns):
    return {c: _cell(row.get(c)) for c in columns}


def _read_rows(path, columns):
    """Rows of an existing ``runs.csv``; a torn last line (a kill mid-write) is cut off the
    file, so that appended rows start on a line of their own."""
    data = path.read_bytes()
    if not data.endswith(b"\n"):
        data = data[:data.rfind(b"\n") + 1]
        os.truncate(path, len(data))
    lines = data.decode().splitlines()
    if not lines:
        return []
    reader = csv.DictReader(lines)
    if reader.fieldnames != columns:
        raise SweepError(f"--resume: {path} has other columns; use another --out")
    return [row for row in reader if None not in row.values()]


class _RowWriter:
    """Appends rows to ``runs.csv``, one flushed write per task (so a kill tears one line)."""

    def __init__(self, path, columns, fresh):
        self.columns = columns
        self.fh = open_append(path, fresh)
        if fresh:
            self.write([dict(zip(columns, columns))])

    def write(self, rows):
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerows([_cell(row.get(c)) for c in self.columns] for row in rows)
        self.fh.write(buf.getvalue())
        self.fh.flush()

    def close(self):
        self.fh.close()


def _write_csv(path, columns, rows):
    """Whole file at once: written aside, then renamed over ``path``."""
    from .io.outputs import atomic_open
    with atomic_open(path, "w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(columns)
        writer.writerows([_cell(row.get(c)) for c in columns] for row in rows)


# --- summary -----------------------------------------------------------------------------------

def _number(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def summarize_rows(rows, keys, groups):
    """Per (grid point, kind) of ``groups``: runs, errors, stable fraction and :data:`STATS` of
    :data:`STAT_KEYS` over the runs without error (``nan`` when there are none).

    ``rows`` hold CSV text (as in ``runs.csv``); std is the population std (ddof = 0) and the
    percentiles interpolate linearly (``numpy.percentile``).
    """
    grouped = {}
    for row in rows:
        grouped.setdefault((tuple(row[k] for k in keys), row["controller"]), []).append(row)
    out = []
    for point, kind in groups:
        group = grouped.get((tuple(v for _, v in point), kind), [])
        ok = [r for r in group if not r["error"]]
        entry = {**dict(point), "controller": kind, "runs": len(group),
                 "errors": len(group) - len(ok),
                 "stable_fraction": (sum(r["stable"] == "true" for r in ok) / len(ok)
                                     if ok else math.nan)}
        for key in STAT_KEYS:
            x = np.array([_number(r[key]) for r in ok])
            stats = ((x.mean(), x.std(), x.min(), x.max(), *np.percentile(x, [5, 95]))
                     if x.size else (math.nan,) * len(STATS))
            entry.update({f"{key}_{s}": float(v) for s, v in zip(STATS, stats)})
        out.append(entry)
    return out


def summary_columns(keys):
    return [*keys, "controller", "runs", "errors", "stable_fraction",
            *(f"{key}_{s}" for key in STAT_KEYS for s in STATS)]


def summary_table(summary, keys):
    """Readable table of :func:`summarize_rows` (rates in %, mean ± std and [p5, p95])."""
    head = [*keys, "controller", "runs", "errors", "stable", "sc_rate %", "ca_rate %",
            "iae mean ± std", "iae [p5, p95]"]
    lines = [head]
    for e in summary:
        lines.append([*(str(e[k]) for k in keys), e["controller"], str(e["runs"]),
                      str(e["errors"]), f"{e['stable_fraction']:.2f}",
                      f"{100 * e['sc_rate_mean']:.2f} ± {100 * e['sc_rate_std']:.2f}",
                      f"{100 * e['ca_rate_mean']:.2f} ± {100 * e['ca_rate_std']:.2f}",
                      f"{e['iae_mean']:.5g} ± {e['iae_std']:.2g}",
                      f"[{e['iae_p5']:.5g}, {e['iae_p95']:.5g}]"])
    widths = [max(len(r[i]) for r in lines) for i in range(len(head))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in lines)


# --- running -----------------------------------------------------------------------------------

def _prepare(out, plan, resume):
    """Check DIR against ``resume``; return the rows already done (empty for a fresh sweep)."""
    out.mkdir(parents=True, exist_ok=True)
    spec_path, runs_path = out / "sweep.json", out / "runs.csv"
    if not resume:
        present = [name for name in _FILES if (out / name).exists()]
        if present:
            raise SweepError(f"--out {out}: holds {', '.join(present)} of another sweep; "
                             "pass --resume to continue it or choose an empty folder")
        return []
    if not spec_path.exists():
        if runs_path.exists():
            raise SweepError(f"--resume: {out} has runs.csv but no sweep.json; choose another "
                             "--out")
        return []
    try:
        old = json.loads(spec_path.read_bytes())
    except (ValueError, UnicodeDecodeError) as exc:
        raise SweepError(f"--resume: {spec_path} is not a sweep description ({exc}); repeat "
                         "the sweep in another --out") from None
    if not isinstance(old, dict):
        raise SweepError(f"--resume: {spec_path} is not a sweep description; repeat the sweep "
                         "in another --out")
    if old != plan.spec():
        diff = sorted(k for k in plan.spec() if old.get(k) != plan.spec()[k])
        raise SweepError(f"--resume: {out} holds a sweep with other {', '.join(diff)}; "
                         "repeat its command or choose another --out")
    columns = row_columns(plan.keys)
    return _read_rows(runs_path, columns) if runs_path.exists() else []


def run_sweep(plan, out, client=None, resume=False, progress=None):
    """Run ``plan`` into folder ``out``; return the summary (:func:`summarize_rows`).

    Parameters
    ----------
    plan : SweepPlan
    out : str or Path
        Folder for ``runs.csv``, ``summary.csv`` and ``sweep.json``.
    client : dask.distributed.Client, optional
        Runs the tasks on its cluster; None runs them here, one after the other.
    resume : bool
        Keep the rows of a previous run of the same plan in ``out`` and run only the tasks
        that are not complete.
    progress : callable, optional
        Called with (tasks done, tasks to run) after each task.

    Raises
    ------
    SweepError
        Bad grid values, a folder holding another sweep, or a plan that differs on --resume.
    """
    from .scenario import ScenarioError
    out = Path(out)
    try:
        scenarios = plan.scenarios()
    except ScenarioError as exc:
        raise SweepError(str(exc)) from None
    keys = plan.keys
    columns = row_columns(keys)
    previous = _prepare(out, plan, resume)
    fresh = not previous
    if fresh:  # nothing to keep: at most a header or a torn line of a killed sweep
        (out / "runs.csv").unlink(missing_ok=True)
    # rows lost to the infrastructure (a dead worker) are run again
    done = {_row_key(r, keys): r for r in previous if not r["error"].startswith(INFRA_PREFIX)}
    tasks = plan.tasks(scenarios)
    todo = [t for t in tasks if not all(_key(t.point, s, k) in done for s in t.seeds
                                        for k in t.scenario["controller"]["kind"])]
    write_text(out / "sweep.json", json.dumps(plan.spec(), indent=1) + "\n")
    writer = _RowWriter(out / "runs.csv", columns, fresh)
    try:
        for i, rows in enumerate(_execute(todo, client)):
            writer.write(rows)
            done.update((_row_key(row, keys),
                         _text(row, columns)) for row in rows)
            if progress:
                progress(i + 1, len(todo))
    finally:
        writer.close()
    groups = [(point, kind) for point, scn in zip(plan.points(), scenarios)
              for kind in scn["controller"]["kind"]]
    ordered = [done[_key(point, seed, kind)] for point, kind in groups for seed in plan.seeds]
    _write_csv(out / "runs.csv", columns, ordered)
    summary = summarize_rows(ordered, keys, groups)
    _write_csv(out / "summary.csv", summary_columns(keys), summary)
    return summary


#: Start of the ``error`` of a run lost to the infrastructure, not to its scenario: such rows
#: do not count as done, so ``--resume`` runs them again.
INFRA_PREFIX = "infrastructure: "
#: Attempts of a task whose worker dies or loses its connection before it becomes error rows.
ATTEMPTS = 3


def _failed(task, exc, attempts):
    """Rows of a task that failed as a whole (its worker died, the connection closed):
    run_task itself turns every error of a run into that run's row."""
    message = (f"{INFRA_PREFIX}{type(exc).__name__} after {attempts} attempts (a worker died or "
               "lost its connection; --resume runs it again)")
    return [_row(task, seed, kind, error=message)
            for kind in task.scenario["controller"]["kind"] for seed in task.seeds]


def _execute(tasks, client, attempts=ATTEMPTS):
    """Rows of each task as it completes (in order when serial); a task whose future fails
    (KilledWorker, CommClosedError, a lost worker) is submitted again, up to ``attempts``.

    Dask blames a dead worker on every task it held, the one queued behind the task that
    killed it too, so a task's last attempt runs alone: when it fails, it failed by itself.
    A future is dropped as soon as its rows are here: while a future is held, a worker that
    dies makes the scheduler compute again every result that worker kept.
    """
    if client is None:
        for task in tasks:
            yield run_task(task)
        return
    from dask.distributed import as_completed
    futures = client.map(run_task, tasks, pure=False)
    task_of = {future.key: (task, 1) for future, task in zip(futures, tasks)}
    pending = as_completed(futures, with_results=True, raise_errors=False)
    del futures
    last = []                       # tasks waiting to run their last attempt alone

    def submit(task, tried):
        future = client.submit(run_task, task, pure=False)
        task_of[future.key] = (task, tried)
        pending.add(future)

    try:
        while True:
            for future, result in pending:
                task, tried = task_of.pop(future.key)
                if future.status != "error":
                    yield result
                elif tried + 1 < attempts:
                    submit(task, tried + 1)
                elif tried < attempts:
                    last.append(task)
                else:  # with raise_errors=False, result is a (type, exception, traceback)
                    yield _failed(task, future.exception(), tried)
                del future, result
            if not last:
                return
            submit(last.pop(0), attempts)
    finally:
        client.cancel(list(pending.futures))
