"""``etpc sweep``: Monte-Carlo sweeps over grid points and seeds (logic in :mod:`etpc.sweep`).

Light on import: :mod:`etpc.sweep`, dask and the test-bed are imported when the command runs.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import sys

from .cli import CliError, add_scenario_args, parse_overrides, print_json
from .io.outputs import check_output_folder, output_folder

__all__ = ["register", "cmd_sweep", "open_client", "check_plan_budget"]


def register(subparsers):
    """Add ``etpc sweep`` to the ``etpc`` console script."""
    p = subparsers.add_parser(
        "sweep", help="run every grid point x seed, write runs.csv and summary.csv",
        description="Run every combination of the --grid values for --seeds seeds (every "
        "controller kind of the scenario), in batches of seeds, on local Dask workers, an "
        "existing Dask cluster, or here (--workers 0).")
    add_scenario_args(p, json_help="print the summary as JSON instead of a table")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="a scenario key by its dotted name and its values (repeatable)")
    p.add_argument("--seeds", type=int, required=True, metavar="N", help="seeds per grid point")
    p.add_argument("--seed-start", type=int, default=0, metavar="S",
                   help="first seed (seeds S..S+N-1; default 0)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="local Dask workers (default: the machine's cores; 0: run here)")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="address of an existing Dask scheduler")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the CSV files")
    engine = p.add_mutually_exclusive_group()
    engine.add_argument("--testbed", action="store_const", dest="engine", const="testbed",
                        default="scalar", help="run on the MuJoCo test-bed")
    engine.add_argument("--batched", action="store_const", dest="engine", const="batch",
                        help="run each task's seeds in one call of the compiled loop "
                        "(etpc.batch; rows equal etpc simulate's bit for bit)")
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep in DIR, running only what is not finished")
    p.add_argument("--batch-size", type=int, default=100, metavar="N",
                   help="seeds per task (default 100)")
    p.set_defaults(func=cmd_sweep)


def open_client(workers=None, scheduler=None):
    """(client, cluster): a LocalCluster of ``workers`` processes, or the cluster at
    ``scheduler`` (cluster None); ``workers == 0``: (None, None), i.e. run in this process."""
    if scheduler is None and workers == 0:
        return None, None
    from dask.distributed import Client, LocalCluster
    if scheduler is not None:
        scheme, sep, rest = scheduler.partition("://")
        if not sep or not scheme.isalnum() or not rest:
            raise CliError(f"--scheduler: expected an address like tcp://HOST:PORT, got "
                           f"{scheduler!r}")
        try:
            return Client(scheduler, timeout=10), None
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise CliError(f"--scheduler: cannot reach {scheduler} ({exc})") from None
    n = (os.cpu_count() or 1) if workers is None else workers
    if n < 0:
        raise CliError(f"--workers: expected a whole number >= 0, got {workers}")
    # Workers inherit an ignored SIGINT: Ctrl-C then stops this process only, which closes
    # the cluster in order, instead of every worker printing its own traceback.
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        # Loopback only, no dashboard: a LocalCluster serves this process alone, and the
        # dashboard would show the workers to anyone who can reach the port.
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None,
                               silence_logs=logging.CRITICAL)
    finally:
        signal.signal(signal.SIGINT, previous)
    return Client(cluster), cluster


#: Exit status of a sweep that completed with error rows (its files are complete).
EXIT_ERROR_ROWS = 3
#: Bytes held per grid point (its validated scenario and task) and per row while a sweep runs.
POINT_BYTES = 30e3
ROW_BYTES = 2e3


def check_plan_budget(plan):
    """Refuse a sweep too large to plan, then validate each grid value once and each point's
    run against its ``run.max_memory`` / ``run.max_wall_time``, before any worker starts.

    The grid is sized before a scenario is built: a 1000 x 1000 grid is one multiplication,
    not 10^6 validations. Raises ValueError (SweepError, ScenarioError, BudgetError).
    """
    import tomllib

    from .budget import BudgetError, check_budget, engine_costs, human_bytes
    from .scenario import find_scenario, load_raw
    points = math.prod(len(values) for _, values in plan.grid)
    base = load_raw(tomllib.loads(find_scenario(plan.scenario).read_text()), plan.overrides,
                    find_scenario(plan.scenario).stem)
    kinds = len(base["controller"]["kind"])
    memory = points * (POINT_BYTES + len(plan.seeds) * kinds * ROW_BYTES)
    limit = base["run"]["max_memory"]
    if memory > limit:
        raise BudgetError(f"--grid: {points} grid points x {len(plan.seeds)} seeds x {kinds} "
                          f"kinds need about {human_bytes(memory)} to plan; run.max_memory is "
                          f"{human_bytes(limit)} (fewer points, or --set run.max_memory=...)")
    raw = tomllib.loads(find_scenario(plan.scenario).read_text())
    for key, values in plan.grid:          # each value once: a bad one is named at once
        for value in values:
            load_raw(raw, [*plan.overrides, (key, value)])
    for point, scn in zip(plan.points(), plan.scenarios()):
        try:
            for kind in scn["controller"]["kind"]:   # a task holds one run at a time
                check_budget(scn, engine_costs(plan.engine, scn, kind), kinds=[kind])
        except BudgetError as exc:
            where = ", ".join(f"{k}={v}" for k, v in point)
            raise BudgetError(f"{exc} [grid point {where}]" if where else str(exc)) from None


def _progress(done, total):
    if sys.stderr.isatty():
        print(f"\rtasks {done}/{total}", end="" if done < total else "\n", file=sys.stderr)


def cmd_sweep(args):
    from .sweep import (
        SweepError,
        SweepPlan,
        parse_grid,
        run_sweep,
        summary_table,
        testbed_simulator,
    )
    if args.seeds < 1:
        raise CliError(f"--seeds: expected a whole number >= 1, got {args.seeds}")
    if args.seed_start < 0:
        raise CliError(f"--seed-start: expected a whole number >= 0, got {args.seed_start}")
    if args.engine == "testbed" and testbed_simulator() is None:
        raise CliError("the test-bed is not installed")
    try:
        check_output_folder(args.out, "--out")
        plan = SweepPlan(args.scenario, tuple(parse_overrides(args.overrides)),
                         tuple(parse_grid(args.grid)),
                         tuple(range(args.seed_start, args.seed_start + args.seeds)),
                         args.engine, args.batch_size)
        check_plan_budget(plan)  # bad values and oversized runs stop here, before any worker
    except (SweepError, ValueError) as exc:
        raise CliError(str(exc)) from None
    client, cluster = open_client(args.workers, args.scheduler)
    try:
        with output_folder(args.out):
            summary = run_sweep(plan, args.out, client, args.resume, _progress)
    except SweepError as exc:
        raise CliError(str(exc)) from None
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    if args.json:
        print_json([{k: None if isinstance(v, float) and math.isnan(v) else v
                     for k, v in entry.items()} for entry in summary])
    else:
        print(summary_table(summary, plan.keys))
    errors = sum(entry["errors"] for entry in summary)
    if errors:
        print(f"etpc: {errors} runs ended with an error (column 'error' of "
              f"{os.path.join(args.out, 'runs.csv')}); exit status {EXIT_ERROR_ROWS}",
              file=sys.stderr)
        return EXIT_ERROR_ROWS
    return 0
