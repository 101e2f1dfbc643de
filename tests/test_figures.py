"""Paper-layout plots and ``etpc figures``: files, tables computed by running, test-bed hook."""

import json
import re

import numpy as np
import pytest

from etpc.cli import main
from etpc.io.figures import Trace, plot_traces
from etpc.runner import simulate_scenario
from etpc.scenario import load_scenario
from etpc.testbed.paper_figures import PAPER_RATES, SIGMA_PAIRS, make_figures

SHORT = [("run.duration", "2")]


def _png(path):
    import matplotlib.image
    return matplotlib.image.imread(path)


def test_plot_is_a_readable_png_with_ink(tmp_path):
    t = np.arange(100) * 0.1
    traces = [Trace(f"v{i}", t, np.ones((100, 1)), (1 - np.exp(-t / (i + 1)))[:, None],
                    np.exp(-t)[:, None], t[::7], t[::3]) for i in range(3)]
    img = _png(plot_traces(traces, tmp_path / "p.png", "three variants"))
    assert img.shape[0] > 500 and img.shape[1] > 800
    assert (img[..., :3] < 0.5).mean() > 0.01  # lines and text, not a blank canvas
    with pytest.raises(ValueError, match="traces"):
        plot_traces([], tmp_path / "none.png")


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    out = tmp_path_factory.mktemp("figs")
    return out, make_figures(out, SHORT, quiet=True, include_testbed=False)


def test_linear_figures_and_report(figures):
    out, result = figures
    for name in ("fig4", "fig5", "fig6", "fig7"):
        assert result[name]["skipped"] is None
        assert _png(out / f"{name}.png").shape[0] > 400
    report = (out / "report.md").read_text()
    for name in ("fig4", "fig5", "fig6", "fig7"):
        assert f"]({name}.png)" in report
    assert result["fig9"]["skipped"] == result["fig10"]["skipped"] is not None
    assert "Not produced" in report and "fig9.png" not in report
    assert json.loads((out / "summaries.json").read_text()).keys() == result.keys()


def test_tables_are_computed_by_running(figures):
    out, result = figures
    scn = load_scenario("example2", SHORT)
    for kind, label in (("delayfree", "delay-free"), ("nocomp", "no compensation"),
                        ("proposed", "proposed")):
        expect = simulate_scenario(scn, kind).summary
        assert result["fig6"]["runs"][label] == expect
    for (su, sy), summary in zip(SIGMA_PAIRS, result["fig7"]["runs"].values()):
        s = load_scenario("example2", [*SHORT, ("trigger.sigma_u", str(su)),
                                       ("trigger.sigma_y", str(sy))])
        assert summary == simulate_scenario(s, "proposed").summary
    # (35) on the varying-delay network uses the designed gains: same K_w as example1-designed.
    designed = result["fig4"]["runs"]["(35)"]
    assert result["fig5"]["runs"]["(35)"]["k_w"] == designed["k_w"]
    assert result["fig5"]["runs"]["(35)"]["k_w"] != result["fig5"]["runs"]["(34)"]["k_w"]
    report = (out / "report.md").read_text()
    for table, fig in (("Table 3", "fig6"), ("Table 4", "fig7")):
        for label, (p_sc, p_ca) in PAPER_RATES[table].items():
            s = result[fig]["runs"][label]
            row = (f"| {label} | {p_sc:.2f} | {100 * s['sc_rate']:.2f} | {p_ca:.2f} | "
                   f"{100 * s['ca_rate']:.2f} |")
            assert row in report


def test_testbed_figures_use_the_experiment_runner(tmp_path):
    seen = []

    def fake_run_experiment(scn):  # stands in for etpc.testbed.experiments.run_experiment
        seen.append((scn["controller"]["kind"], scn["trigger"]["sigma_u"]))
        return {k: simulate_scenario(scn, k) for k in scn["controller"]["kind"]}

    result = make_figures(tmp_path, [("run.duration", "1")], quiet=True,
                          experiment_runner=fake_run_experiment,
                          experiment_scenarios=("example2", "example2"))
    assert result["fig9"]["skipped"] is None and result["fig10"]["skipped"] is None
    assert (tmp_path / "fig10.png").exists()
    assert seen[:3] == [(["delayfree"], 0.01), (["nocomp"], 0.01), (["proposed"], 0.01)]
    assert seen[3:] == [(["proposed"], su) for su, _ in SIGMA_PAIRS]
    assert "**Table 5**" in (tmp_path / "report.md").read_text()


def test_missing_testbed_scenario_is_a_note_not_a_crash(tmp_path):
    result = make_figures(tmp_path, [("run.duration", "0.5")], quiet=True,
                          experiment_runner=lambda scn: {},
                          experiment_scenarios=("no-such-experiment",) * 2)
    assert re.search("not available", result["fig9"]["skipped"])
    assert "not available" in (tmp_path / "report.md").read_text()


def test_figures_cli_errors_are_one_line(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    for argv in (["figures", "--out", str(tmp_path / "file"), "--quiet"],
                 ["figures", "--out", str(tmp_path / "o"), "--set", "run.duration=-1"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("etpc: error:"), err
