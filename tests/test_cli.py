"""The ``etpc`` console script: JSON shapes, logs, built-ins, and one-line errors with status 2."""

import csv
import json
import subprocess
import sys

import pytest

from etpc.cli import main
from etpc.scenario import ScenarioError, builtin_scenarios, load_scenario


def _json(capsys, *argv):
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_comparison_json_and_narrowing(capsys):
    out = _json(capsys, "simulate", "example2", "--set", "run.duration=5", "--json")
    assert out["scenario"] == "example2"
    assert set(out["runs"]) == {"delayfree", "nocomp", "proposed"}
    one = _json(capsys, "simulate", "example2", "--set", "run.duration=5", "--set",
                "controller.kind=proposed", "--json")
    for key in ("sc_rate", "ca_rate", "iae", "steady_state_error", "max_abs_error", "stable",
                "controller", "k_w", "steps", "delay_bound_violations"):
        assert key in one
    assert one == out["runs"]["proposed"]
    assert one["paper_k_w"] == [[-1.954]] and one["steps"] == 500


def test_log_csv(tmp_path, capsys):
    path = tmp_path / "run.csv"
    assert main(["simulate", "example1", "--set", "run.duration=2", "--log", str(path)]) == 0
    assert "sc_rate" in capsys.readouterr().out
    rows = list(csv.DictReader(path.open()))
    assert len(rows) == 20
    # Example 1 is dimensionless: only time and delays carry a unit
    for col in ("k", "t_s", "r", "y_s", "u", "u_applied", "d_sc_samples", "d_ca_samples",
                "sc_sent", "ca_sent"):
        assert col in rows[0]
    assert not list(tmp_path.glob("*.part"))


def test_log_csv_headers_carry_units(tmp_path):
    """The Hover's roll model: angles in rad (as logged, whatever the plots show), the
    control action in V; the values are the log's own, at full precision."""
    path = tmp_path / "run.csv"
    assert main(["simulate", "example2", "--set", "run.duration=1", "--set",
                 "controller.kind=proposed", "--json", "--log", str(path)]) == 0
    rows = list(csv.DictReader(path.open()))
    assert {"t_s", "r_rad", "y_s_rad", "u_V", "u_applied_V", "w_V"} <= set(rows[0])
    assert float(rows[-1]["t_s"]) == pytest.approx(0.99) and rows[0]["sc_sent"] in ("0", "1")


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out.splitlines()
    names = {line.split()[0] for line in out}
    assert {"example1", "example1-designed", "example1-varying", "example2"} <= names


@pytest.mark.parametrize("argv, message", [
    (["simulate", "example2", "--set", "trigger.sigmau=1"], "unknown key 'trigger.sigmau'"),
    (["simulate", "example2", "--set", "trigger.sigma_u=-1"], "trigger.sigma_u: got -1"),
    (["simulate", "example2", "--set", "controller.kind=smith"], "controller.kind"),
    (["simulate", "example2", "--set", "controller.K=[[0, 0]]"], "K: A + BK is not Schur"),
    (["simulate", "example2", "--set", "network.sc.delay=[5, 1]"], "network.sc.delay"),
    (["simulate", "example2", "--set", "nonsense"], "--set: expected KEY=VALUE"),
    (["simulate", "nowhere"], "SCENARIO: 'nowhere'"),
    (["simulate", "missing.toml"], "SCENARIO: no file"),
    (["frobnicate"], "invalid choice"),
])
def test_bad_input_is_one_line_and_status_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and message in err and err.startswith("etpc: error:")


def test_console_script_exit_status(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant]\nA = 1\n")
    proc = subprocess.run([sys.executable, "-m", "etpc", "simulate", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "plant.B: required" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_every_builtin_validates():
    for name in builtin_scenarios():
        assert load_scenario(name)["name"]


def test_override_creates_and_parses():
    scn = load_scenario("example1", [("network.sc.loss", "{kind = 'bernoulli', p = 0.2}"),
                                     ("network.sc.max_consecutive_losses", "3")])
    assert scn["network"]["sc"]["loss"] == {"kind": "bernoulli", "p": 0.2}
    with pytest.raises(ScenarioError, match="network.sc.loss"):
        load_scenario("example1", [("network.sc.loss", "{kind = 'bernoulli'}")])


def test_lossy_link_needs_a_cap(capsys):
    assert main(["simulate", "example1", "--set", "network.sc.loss={kind='bernoulli', p=0.1}"]) == 2
    assert "network.sc.max_consecutive_losses: must be >= 1" in capsys.readouterr().err


LOSSY = ["--set", 'network.sc.loss={kind="bernoulli", p=0.3}', "--set",
         "network.sc.max_consecutive_losses=2", "--set", "run.duration=20", "--set",
         "controller.kind=proposed"]


def test_violations_after_losses_are_explained(capsys):
    out = _json(capsys, "simulate", "example2", *LOSSY, "--json")
    n = out["delay_bound_violations"]
    assert n > 0
    assert main(["simulate", "example2", *LOSSY]) == 0
    assert f"{n} ({n} after lost packets: expected)" in capsys.readouterr().out


def test_violations_of_declared_bounds_are_not_excused(capsys):
    argv = ["simulate", "example2", "--set", "network.sc.bounds=[1,5]", "--set",
            "run.duration=20", "--set", "controller.kind=proposed"]
    assert _json(capsys, *argv, "--json")["delay_bound_violations"] > 0
    assert main(argv) == 0
    assert "expected" not in capsys.readouterr().out


def test_every_written_file_is_named_on_stderr_with_json(tmp_path, capsys):
    log, mcap = tmp_path / "r.csv", tmp_path / "r.mcap"
    assert main(["simulate", "example1", "--set", "run.duration=2", "--json", "--log", str(log),
                 "--mcap", str(mcap)]) == 0
    captured = capsys.readouterr()
    json.loads(captured.out)                        # stdout stays one JSON object
    assert f"wrote {log}" in captured.err and f"wrote {mcap}" in captured.err


def test_a_planted_symlink_is_not_followed(tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me\n")
    for name in ("r.csv.part", "r.csv.x.part"):
        (tmp_path / name).symlink_to(victim)
    assert main(["simulate", "example1", "--set", "run.duration=2", "--log",
                 str(tmp_path / "r.csv")]) == 0
    assert victim.read_text() == "keep me\n"
    assert (tmp_path / "r.csv").read_text().startswith("k,")


def test_several_kinds_say_their_file_names(tmp_path, capsys):
    assert main(["simulate", "example2", "--set", "run.duration=1", "--log",
                 str(tmp_path / "r.csv")]) == 0
    err = capsys.readouterr().err
    assert "one file per run" in err and "r-proposed.csv" in err


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    from etpc.io.outputs import atomic_open
    target = tmp_path / "a.csv"
    target.write_text("old\n")
    with pytest.raises(RuntimeError), atomic_open(target) as fh:
        fh.write("half")
        raise RuntimeError("disk full")
    assert target.read_text() == "old\n" and sorted(p.name for p in tmp_path.iterdir()) == ["a.csv"]
    with atomic_open(target) as fh:
        fh.write("new\n")
    assert target.read_text() == "new\n" and len(list(tmp_path.iterdir())) == 1


def test_a_reader_that_goes_away_gets_no_traceback():
    import subprocess
    import sys
    proc = subprocess.Popen([sys.executable, "-m", "etpc", "simulate", "example2", "--json",
                             "--set", "run.duration=1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # like `| head -c 0`: the pipe is closed before etpc writes
    err = proc.stderr.read().decode()
    assert proc.wait() == 141
    assert "Traceback" not in err
