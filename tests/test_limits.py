"""Extreme and bad inputs: one line and exit 2 before any work, or a bounded successful run.

Every case runs in a worker process whose peak resident memory must stay under 1 GB for the
interpreter, numpy, numba, MuJoCo, cvxpy and the command together (checked after each
command), with its address space capped at 2 GB (RLIMIT_AS: LLVM and the BLAS threads reserve
address space they never touch, so 1 GB of address space is not 1 GB of memory): an input
that allocates past its estimate fails there with a MemoryError instead of passing. The alarm
is a guard against hangs, not a speed assertion.
"""

from types import SimpleNamespace

import pytest
from _cli_worker import start

LIMIT = 2 << 30  # bytes of address space of the worker
MEMORY = 1 << 30  # bytes of peak resident memory a command may reach
GUARD = 120      # s per command: a hang fails the test instead of the suite


@pytest.fixture(scope="module")
def etpc():
    run, stop = start(LIMIT, GUARD)

    def command(args, cwd):
        res = run(args, cwd)
        assert res["rss"] < MEMORY, f"{args}: peak resident memory {res['rss'] / 1e6:.0f} MB"
        return SimpleNamespace(returncode=res["rc"], stderr=res["err"], stdout=res["out"])
    yield command
    stop()


GRID = ",".join(str(i) for i in range(1, 1001))
HOLD = '{kind = "uniform", low = 1, high = 17, hold = 100000000}'

REFUSED = [
    # group 1: memory
    (["simulate", "example2", "--set", "run.duration=1e6"], "run.duration"),
    (["simulate", "example2", "--set", "run.duration=1e8"], "run.duration"),
    (["simulate", "example2", "--set", "run.duration=1e12"], "run.duration"),
    (["simulate", "example2", "--set", "network.sc.bounds=[0,3000]"], "network.sc.bounds"),
    (["simulate", "example2", "--set", "network.sc.bounds=[0,10000]"], "network.sc.bounds"),
    (["simulate", "example2", "--set", "network.sc.delay=[1,1000000000]"], "network.sc.delay"),
    (["design", "analyze", "example1", "--set", "network.sc.bounds=[0,5000]"],
     "network.sc.bounds"),
    (["sweep", "example1", "--seeds", "1", "--workers", "0", "--out", "s",
      "--grid", f"trigger.sigma_u={GRID}", "--grid", f"trigger.sigma_y={GRID}"], "--grid"),
    # group 2: one line instead of a traceback
    (["sweep", "example1", "--seeds", "1", "--scheduler", "notaurl", "--out", "s"],
     "--scheduler"),
    (["simulate", "example1", "--set", "network.ca.bounds=[0,100000]"], "network.ca.bounds"),
    (["testbed", "experiment1", "--set", "testbed.video_width=1000000000", "--video", "v.mp4",
      "--out", "o"], "testbed.video_width"),
    (["testbed", "experiment1", "--set", "testbed.video_width=30000", "--set", "run.duration=1",
      "--video", "v.mp4", "--out", "o"], "testbed.video_width"),  # past OpenGL's frame size
    (["testbed", "experiment1", "--set", 'testbed.model="folder"', "--out", "o"],
     "testbed.model"),
    # group 3: outputs checked first
    (["simulate", "example1", "--mcap", "/proc/x.mcap"], "--mcap"),
    (["simulate", "example1", "--mcap", "folder"], "--mcap"),
    (["simulate", "example1", "--log", "/nonexistent/x.csv"], "--log"),
    (["testbed", "experiment1", "--out", "file.txt"], "--out"),
    (["sweep", "example1", "--seeds", "1", "--workers", "0", "--out", "file.txt"], "--out"),
    (["design", "ccl", "example1", "--out", "/nonexistent/d.toml"], "--out"),
    (["testbed", "experiment1", "--mcap", "/proc/x.mcap", "--out", "o"], "--mcap"),
    (["report", "missing.mcap", "--plot", "/nonexistent/p.png"], "--plot"),
    (["figures", "--out", "file.txt", "--no-testbed"], "--out"),
    # group 5: unbounded work
    (["testbed", "experiment1", "--set", "testbed.physics_timestep=1e-9", "--out", "o"],
     "testbed.physics_timestep"),
    (["sweep", "experiment1", "--testbed", "--seeds", "1", "--workers", "0", "--out", "s",
      "--set", "testbed.physics_timestep=1e-9"], "testbed.physics_timestep"),
    (["testbed", "identify", "--set", "testbed.physics_timestep=1e-9"],
     "testbed.physics_timestep"),
]


@pytest.fixture
def workdir(tmp_path):
    (tmp_path / "folder").mkdir()
    (tmp_path / "file.txt").write_text("precious\n")
    return tmp_path


def _listing(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize("args, key", REFUSED, ids=[" ".join(a)[:60] for a, _ in REFUSED])
def test_refused_with_one_line_naming_the_key(etpc, workdir, args, key):
    before = _listing(workdir)
    proc = etpc(args, workdir)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("etpc: error: "), proc.stderr[-2000:]
    assert key in lines[0]
    assert _listing(workdir) == before           # nothing half-written, no empty --out
    assert (workdir / "file.txt").read_text() == "precious\n"


@pytest.mark.parametrize("text", [
    b"[run]\nduration = " + b"9" * 5000 + b"\n",          # past Python's int-to-text limit
    b"[run]\nduration = " + b"9" * 400 + b"\n",           # past a float
    "[run]\nduration = 4 # é\n".encode("utf-16"),        # not UTF-8
    b"x = " + b"[" * 5000 + b"]" * 5000 + b"\n"])          # past Python's stack
def test_an_unreadable_scenario_file_is_one_line(etpc, workdir, text):
    (workdir / "s.toml").write_bytes(text)
    proc = etpc(["simulate", "s.toml"], workdir)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr[-2000:]


def test_corrupt_sweep_json_on_resume_is_one_line(etpc, workdir):
    (workdir / "s").mkdir()
    (workdir / "s" / "sweep.json").write_bytes(b"\xff\xfe{not json")
    proc = etpc(["sweep", "example1", "--seeds", "1", "--workers", "0", "--out", "s",
                 "--resume"], workdir)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "sweep.json" in proc.stderr


@pytest.mark.parametrize("key, value", [
    ("network.sc.delay", HOLD), ("disturbance.unknown_hold", "100000000")])
def test_a_hold_longer_than_the_run_is_a_bounded_run(etpc, workdir, key, value):
    proc = etpc(["simulate", "example2", "--set", "run.duration=4", "--set", f"{key}={value}",
                 "--json"], workdir)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert '"stable": true' in proc.stdout


def test_raising_the_limit_lets_the_run_start(etpc, workdir):
    """The limit is a key: the same run is refused at 1 kB and runs at the default."""
    args = ["simulate", "example1", "--set", "run.duration=4", "--json"]
    small = etpc([*args, "--set", "run.max_memory=1e3"], workdir)
    assert small.returncode == 2 and "run.max_memory is 1 kB" in small.stderr
    assert etpc(args, workdir).returncode == 0


@pytest.mark.parametrize("overrides", [
    [("run.duration", "300"), ("controller.kind", "proposed")],       # the log dominates
    [("network.sc.bounds", "[0,600]")],                                 # the ESO tables do
], ids=["log", "tables"])
def test_the_estimate_bounds_what_a_run_allocates(overrides):
    """The estimate is an upper bound of the run's peak allocation, and not a loose one."""
    import tracemalloc

    from etpc.budget import run_costs
    from etpc.runner import simulate_scenario
    from etpc.scenario import load_scenario
    scn = load_scenario("example2" if overrides[0][0] == "run.duration" else "example1",
                        overrides)
    estimate = sum(c.memory for c in run_costs(scn))
    simulate_scenario(scn.copy() | {"run": dict(scn["run"], duration=1.0)},
                      scn["controller"]["kind"][0])   # the compiled code loads outside the trace
    tracemalloc.start()
    try:
        for kind in scn["controller"]["kind"]:
            simulate_scenario(scn, kind)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= estimate <= 4 * peak, (peak, estimate)
