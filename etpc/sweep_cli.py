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

__all__ = ["register", "cmd_sweep", "open_client"]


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
        try:
            return Client(scheduler, timeout=10), None
        except (OSError, TimeoutError) as exc:
            raise CliError(f"--scheduler: cannot reach {scheduler} ({exc})") from None
    n = (os.cpu_count() or 1) if workers is None else workers
    if n < 0:
        raise CliError(f"--workers: expected a whole number >= 0, got {workers}")
    # Workers inherit an ignored SIGINT: Ctrl-C then stops this process only, which closes
    # the cluster in order, instead of every worker printing its own traceback.
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.CRITICAL)
    finally:
        signal.signal(signal.SIGINT, previous)
    return Client(cluster), cluster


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
        plan = SweepPlan(args.scenario, tuple(parse_overrides(args.overrides)),
                         tuple(parse_grid(args.grid)),
                         tuple(range(args.seed_start, args.seed_start + args.seeds)),
                         args.engine, args.batch_size)
        plan.scenarios()  # bad values stop here, before any worker starts
    except (SweepError, ValueError) as exc:
        raise CliError(str(exc)) from None
    client, cluster = open_client(args.workers, args.scheduler)
    try:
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
