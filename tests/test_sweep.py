"""etpc sweep: rows equal single `etpc simulate` runs; serial = local workers; resume; errors."""

import csv
import json
import os

import pytest

import etpc.sweep as sweep
import etpc.sweep_cli as sweep_cli
from etpc.cli import main
from etpc.sweep import SweepError, SweepPlan, parse_grid, row_columns, run_sweep

SHORT = ["--set", "run.duration=3"]
GRID = ["--grid", "trigger.sigma_u=0.001,0.01,0.1"]


def _sweep(capsys, out, *extra, duration=SHORT):
    code = main(["sweep", "example2", *duration, *GRID, "--seeds", "4", "--out", str(out),
                 *extra])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return captured.out


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _figure_equal(cell, value):
    if isinstance(value, str):
        return cell == value
    if isinstance(value, bool):
        return cell == ("true" if value else "false")
    if value is None:
        return cell == ""
    if isinstance(value, float):
        return float(cell) == value  # repr round-trips: exact
    if isinstance(value, int):
        return int(cell) == value
    return json.loads(cell) == value


@pytest.mark.parametrize("engine", ["batch", "scalar"])
def test_rows_equal_single_simulate_runs(tmp_path, capsys, engine):
    """Every figure of every row, exactly; the batched sweep over the full 60 s runs."""
    duration = [] if engine == "batch" else SHORT
    table = _sweep(capsys, tmp_path / "s", "--workers", "0",
                   *(["--batched"] if engine == "batch" else []), duration=duration)
    assert "sc_rate %" in table and "proposed" in table
    rows = _rows(tmp_path / "s" / "runs.csv")
    assert len(rows) == 3 * 4 * 3          # sigma values x seeds x controller kinds
    for sigma in ("0.001", "0.01", "0.1"):
        for seed in range(4):
            assert main(["simulate", "example2", *duration, "--set", f"run.seed={seed}",
                         "--set", f"trigger.sigma_u={sigma}", "--json"]) == 0
            runs = json.loads(capsys.readouterr().out)["runs"]
            for kind, summary in runs.items():
                [row] = [r for r in rows if (r["trigger.sigma_u"], r["run.seed"],
                                             r["controller"]) == (sigma, str(seed), kind)]
                assert row["error"] == ""
                assert set(summary) <= set(row)
                for key, value in summary.items():
                    assert _figure_equal(row[key], value), (
                        sigma, seed, kind, key)
    summary = _rows(tmp_path / "s" / "summary.csv")
    assert len(summary) == 9 and all(r["runs"] == "4" for r in summary)


@pytest.mark.slow
def test_local_workers_and_batch_size_do_not_change_a_byte(tmp_path, capsys):
    _sweep(capsys, tmp_path / "serial", "--workers", "0")
    _sweep(capsys, tmp_path / "dask", "--workers", "2", "--batch-size", "3")
    for name in ("runs.csv", "summary.csv"):
        assert (tmp_path / "serial" / name).read_bytes() == (tmp_path / "dask" / name).read_bytes()


def test_scheduler_address_uses_that_cluster(tmp_path, capsys):
    from dask.distributed import Client, LocalCluster
    _sweep(capsys, tmp_path / "serial", "--workers", "0")
    with LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster:
        _sweep(capsys, tmp_path / "remote", "--scheduler", cluster.scheduler_address)
        with Client(cluster) as client:     # the command left the cluster running
            assert len(client.scheduler_info()["workers"]) == 1
    for name in ("runs.csv", "summary.csv"):
        serial, remote = (tmp_path / where / name for where in ("serial", "remote"))
        assert serial.read_bytes() == remote.read_bytes()


def _plan(**kw):
    grid = tuple(parse_grid(["trigger.sigma_u=0.001,0.1"]))
    args = dict(scenario="example1-varying", overrides=(("run.duration", "4"),), grid=grid,
                seeds=tuple(range(5)), batch_size=2)
    args.update(kw)
    return SweepPlan(**args)


def test_interrupted_sweep_keeps_rows_and_resumes_to_the_same_files(tmp_path):
    full = tmp_path / "full"
    run_sweep(_plan(), full)

    def stop_after_two(done, total):
        if done == 2:
            raise KeyboardInterrupt

    part = tmp_path / "part"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(_plan(), part, progress=stop_after_two)
    kept = _rows(part / "runs.csv")
    assert len(kept) == 4 and not (part / "summary.csv").exists()
    # A kill in the middle of a write leaves a torn last line: it is dropped and rerun.
    with open(part / "runs.csv", "a") as fh:
        fh.write("0.1,4,proposed,40,4.0,0.2")
    ran = []

    def stop_again(done, total):
        ran.append(total)
        if done == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(_plan(), part, resume=True, progress=stop_again)
    assert ran == [6 - 2] and len(_rows(part / "runs.csv")) == 4 + 1   # on a line of its own
    run_sweep(_plan(), part, resume=True, progress=lambda done, total: ran.append(total))
    assert ran[-1] == 6 - 3
    for name in ("runs.csv", "summary.csv"):
        assert (part / name).read_bytes() == (full / name).read_bytes()


def test_out_and_resume_checks(tmp_path):
    run_sweep(_plan(), tmp_path)
    with pytest.raises(SweepError, match="--resume"):
        run_sweep(_plan(), tmp_path)
    with pytest.raises(SweepError, match="seeds"):
        run_sweep(_plan(seeds=(0, 1)), tmp_path, resume=True)
    run_sweep(_plan(batch_size=5), tmp_path, resume=True)    # nothing left to run
    (tmp_path / "sweep.json").unlink()
    with pytest.raises(SweepError, match="no sweep.json"):
        run_sweep(_plan(), tmp_path, resume=True)


def test_failing_runs_become_rows(tmp_path):
    plan = _plan(grid=tuple(parse_grid(["controller.K=[[-0.2951, -0.4439]],[[1.0, 1.0]]"])),
                 seeds=(0, 1))
    summary = run_sweep(plan, tmp_path)
    rows = _rows(tmp_path / "runs.csv")
    bad = [r for r in rows if r["controller.K"] == "[[1.0, 1.0]]"]
    assert len(bad) == 2 and all("not Schur" in r["error"] and r["iae"] == "" for r in bad)
    assert all(r["error"] == "" for r in rows if r not in bad)
    assert [s["errors"] for s in summary] == [0, 2]


def test_testbed_runs_through_simulate_testbed_batch(tmp_path, monkeypatch):
    from etpc.runner import simulate_scenario
    calls = []

    def fake(scns, kind):
        calls.extend((scn["run"]["seed"], kind) for scn in scns)
        return [simulate_scenario(scn, kind) for scn in scns]

    monkeypatch.setattr(sweep, "testbed_batch_simulator", lambda: fake)
    run_sweep(_plan(engine="testbed", seeds=(0, 1)), tmp_path / "tb")
    run_sweep(_plan(seeds=(0, 1)), tmp_path / "lin")
    assert sorted(calls) == [(0, "proposed"), (0, "proposed"), (1, "proposed"), (1, "proposed")]
    tb, lin = _rows(tmp_path / "tb" / "runs.csv"), _rows(tmp_path / "lin" / "runs.csv")
    assert [r["sc_transmissions"] for r in tb] == [r["sc_transmissions"] for r in lin]


@pytest.mark.parametrize("args, message", [
    (["--grid", "trigger.sigma_u=0.1,-1"], "trigger.sigma_u"),
    (["--grid", "trigger.sigma_u"], "--grid"),
    (["--grid", "run.seed=1,2"], "--seeds"),
    (["--grid", "nope.key=1"], "nope"),
    (["--seeds", "0"], "--seeds"),
    (["--workers", "two"], "--workers"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    argv = ["sweep", "example1", "--out", str(tmp_path), "--workers", "0", *args]
    if "--seeds" not in args:
        argv += ["--seeds", "1"]
    if args[0] == "--workers":
        argv.remove("0")
        argv.remove("--workers")
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_testbed_rows_equal_the_testbeds_own_runs(tmp_path):
    experiments = pytest.importorskip("etpc.testbed.experiments")
    from etpc.scenario import load_scenario
    overrides = (("run.duration", "0.5"), ("run.seed", "3"))
    plan = SweepPlan("experiment1", overrides[:1], (), (3,), engine="testbed")
    run_sweep(plan, tmp_path)
    rows = {r["controller"]: r for r in _rows(tmp_path / "runs.csv")}
    own = experiments.run_experiment(load_scenario("experiment1", list(overrides)))
    assert set(rows) == set(own)
    for kind, result in own.items():
        for key, value in result.summary.items():
            assert _figure_equal(rows[kind][key], value), (kind, key)


def test_testbed_missing_is_exit_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sweep, "testbed_simulator", lambda: None)
    assert main(["sweep", "example1", "--seeds", "1", "--out", str(tmp_path), "--testbed"]) == 2
    assert capsys.readouterr().err.strip().endswith("the test-bed is not installed")


def test_grid_values_may_hold_commas():
    assert parse_grid(["network.sc.delay=[1,3],{kind='constant', value=2}"]) == [
        ("network.sc.delay", ("[1,3]", "{kind='constant', value=2}"))]
    assert row_columns(["a.b"])[:3] == ["a.b", "run.seed", "controller"]


# --- faults: infrastructure failures are retried, error rows exit 3 ---------------------------

def _flaky(failures, folder):
    """run_task whose first ``failures`` calls per task die as a lost worker would (calls are
    counted in files: dask hands each attempt its own copy of the function)."""
    from distributed.comm import CommClosedError
    real = sweep.run_task
    folder.mkdir()

    def run_task(task):
        key = repr((task.point, task.seeds)).encode().hex()
        calls = len(list(folder.glob(f"{key}-*"))) + 1
        (folder / f"{key}-{calls}").touch()
        if calls <= failures:
            raise CommClosedError("in <TCP (closed)>: Stream is closed")
        return real(task)
    return run_task


def test_a_lost_worker_is_retried_and_changes_no_row(tmp_path, capsys, monkeypatch):
    from dask.distributed import LocalCluster
    _sweep(capsys, tmp_path / "serial", "--workers", "0")
    monkeypatch.setattr(sweep, "run_task", _flaky(2, tmp_path / "calls"))  # 3 attempts
    with LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster:
        _sweep(capsys, tmp_path / "flaky", "--scheduler", cluster.scheduler_address)
    for name in ("runs.csv", "summary.csv"):
        assert (tmp_path / "serial" / name).read_bytes() == (tmp_path / "flaky" / name).read_bytes()


def test_a_task_that_keeps_failing_exits_3_and_resume_reruns_it(tmp_path, capsys, monkeypatch):
    from dask.distributed import LocalCluster
    _sweep(capsys, tmp_path / "serial", "--workers", "0")
    out = tmp_path / "lost"
    argv = ["sweep", "example2", *SHORT, *GRID, "--seeds", "4", "--out", str(out)]
    with LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster:
        monkeypatch.setattr(sweep, "run_task", _flaky(100, tmp_path / "calls"))
        assert main([*argv, "--scheduler", cluster.scheduler_address]) == 3
        err = capsys.readouterr().err
        assert "ended with an error" in err and "exit status 3" in err
        rows = _rows(out / "runs.csv")
        assert rows and all(r["error"] == "infrastructure: CommClosedError after 3 attempts (a "
                            "worker died or lost its connection; --resume runs it again)"
                            for r in rows)
        monkeypatch.undo()
        assert main([*argv, "--scheduler", cluster.scheduler_address, "--resume"]) == 0
    capsys.readouterr()
    for name in ("runs.csv", "summary.csv"):
        assert (tmp_path / "serial" / name).read_bytes() == (out / name).read_bytes()


def test_error_rows_exit_3(tmp_path, capsys):
    code = main(["sweep", "example1", "--set", "run.duration=2", "--seeds", "1", "--workers",
                 "0", "--grid", "controller.K=[[-0.2951, -0.4439]],[[1.0, 1.0]]",
                 "--out", str(tmp_path / "s")])
    assert code == 3 and "1 runs ended with an error" in capsys.readouterr().err


def _listening(processes):
    out = []
    for proc in processes:
        for conn in proc.net_connections(kind="inet"):
            if conn.status == "LISTEN":
                out.append(conn.laddr.ip)
    return out


def test_local_cluster_listens_on_loopback_only():
    import psutil

    from etpc.sweep_cli import open_client
    client, cluster = open_client(workers=1)
    try:
        me = psutil.Process()
        addresses = _listening([me, *me.children(recursive=True)])
    finally:
        client.close()
        cluster.close()
    assert addresses, "the cluster should listen somewhere"
    assert set(addresses) <= {"127.0.0.1", "::1"}, addresses


# --- faults with real worker processes: a worker SIGKILLed while it runs a task -------------

POISON = ("trigger.sigma_u", "0.001")   # the first grid point: it runs first on one worker


def _killer(folder, every):
    """run_task that SIGKILLs its worker process on the first attempt (every attempt if
    ``every``) of the poisoned grid point's first task, once another task is queued on that
    worker (at most 2 s), so that the death also hits a task that did nothing wrong. Every
    call leaves a file ``SIGMA-FIRSTSEED-ATTEMPT`` in ``folder``."""
    real = sweep.run_task
    folder.mkdir()

    def run_task(task):
        name = f"{dict(task.point)[POISON[0]]}-{task.seeds[0]}"
        attempt = len(list(folder.glob(f"{name}-*"))) + 1
        (folder / f"{name}-{attempt}").touch()
        if POISON in task.point and task.seeds[0] == 0 and (every or attempt == 1):
            import signal
            import time

            from distributed import get_worker
            worker, deadline = get_worker(), time.monotonic() + 2
            while not worker.state.ready and time.monotonic() < deadline:
                time.sleep(0.02)
            os.kill(os.getpid(), signal.SIGKILL)
        return real(task)
    return run_task


def _calls(folder):
    """(attempts of the poisoned task, calls of the other tasks)."""
    names = [p.name for p in folder.iterdir()]
    poisoned = [n for n in names if n.startswith(f"{POISON[1]}-0-")]
    return len(poisoned), len(names) - len(poisoned)


def _killed_sweep(capsys, tmp_path, monkeypatch, name, workers, every, resume=False):
    import dask
    import distributed  # noqa: F401  (its config defaults, before dask.config.set undoes them)
    argv = ["sweep", "example2", *SHORT, *GRID, "--seeds", "4", "--batch-size", "2",
            "--workers", str(workers), "--out", str(tmp_path / name)]
    if not resume:
        monkeypatch.setattr(sweep, "run_task", _killer(tmp_path / f"{name}-calls", every))
    # Dask's own retries off: the first death of a worker fails the tasks it held.
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        code = main([*argv, *(["--resume"] if resume else [])])
    monkeypatch.undo()
    return code, capsys.readouterr()


@pytest.mark.slow
def test_a_killed_worker_is_retried_and_changes_no_row(tmp_path, capsys, monkeypatch):
    _sweep(capsys, tmp_path / "serial", "--workers", "0", "--batch-size", "2")
    code, captured = _killed_sweep(capsys, tmp_path, monkeypatch, "killed", 2, every=False)
    assert code == 0, captured.err
    assert _calls(tmp_path / "killed-calls")[0] == 2    # killed, then retried
    for name in ("runs.csv", "summary.csv"):
        serial, killed = (tmp_path / where / name for where in ("serial", "killed"))
        assert serial.read_bytes() == killed.read_bytes()


@pytest.mark.slow
def test_a_task_that_kills_its_worker_every_time_is_its_own_error(tmp_path, capsys,
                                                                   monkeypatch):
    _sweep(capsys, tmp_path / "serial", "--workers", "0", "--batch-size", "2")
    code, captured = _killed_sweep(capsys, tmp_path, monkeypatch, "lost", 1, every=True)
    assert code == sweep_cli.EXIT_ERROR_ROWS
    assert captured.err.strip().splitlines()[-1] == (
        f"etpc: 6 runs ended with an error (column 'error' of {tmp_path / 'lost' / 'runs.csv'}); "
        "exit status 3")
    poisoned, others = _calls(tmp_path / "lost-calls")
    # The tasks that had finished on the dying worker are not computed again (but one whose
    # result was not fetched yet may be, at each of the 2 deaths while other tasks run).
    assert poisoned == sweep.ATTEMPTS and 5 <= others <= 5 + 2
    serial, lost = _rows(tmp_path / "serial" / "runs.csv"), _rows(tmp_path / "lost" / "runs.csv")
    assert len(lost) == len(serial) == 36
    for want, got in zip(serial, lost):
        if got[POISON[0]] == POISON[1] and got["run.seed"] in ("0", "1"):   # its 2 seeds x 3 kinds
            assert got["error"] == ("infrastructure: KilledWorker after 3 attempts (a worker "
                                    "died or lost its connection; --resume runs it again)")
            assert all(got[k] == "" for k in sweep.SUMMARY_KEYS)
        else:    # the tasks that shared the dying worker were retried: their rows are right
            assert got == want
    code, captured = _killed_sweep(capsys, tmp_path, monkeypatch, "lost", 1, False, resume=True)
    assert code == 0, captured.err
    for name in ("runs.csv", "summary.csv"):
        assert (tmp_path / "serial" / name).read_bytes() == (tmp_path / "lost" / name).read_bytes()
