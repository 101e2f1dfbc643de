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


def _svg_text(path):
    return path.read_text()


@pytest.fixture
def svg_text(monkeypatch):
    import matplotlib
    monkeypatch.setitem(matplotlib.rcParams, "svg.fonttype", "none")   # text stays text


def test_format_follows_the_extension_and_others_are_refused(tmp_path, capsys):
    base = ["simulate", "example1", "--set", "run.duration=2", "--quiet"]
    assert main([*base, "--plot", str(tmp_path / "x.pdf")]) == 0
    assert (tmp_path / "x.pdf").read_bytes()[:5] == b"%PDF-"
    assert main([*base, "--plot", str(tmp_path / "x.svg")]) == 0
    assert b"<svg" in (tmp_path / "x.svg").read_bytes()[:400]
    capsys.readouterr()
    for argv in ([*base, "--plot", str(tmp_path / "x.bmp")],
                 [*base, "--plot", str(tmp_path / "x.jpg"), "--mcap", str(tmp_path / "r.mcap")],
                 [*base, "--plot", str(tmp_path / "y.png"), "--dpi", "0"],
                 ["report", str(tmp_path / "none.mcap"), "--plot", str(tmp_path / "x.bmp")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("etpc: error:"), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.pdf", "x.svg"]   # no work done


def test_dpi_sets_the_png_resolution(tmp_path):
    t = np.arange(20) * 0.1
    tr = Trace("proposed", t, np.ones((20, 1)), np.ones((20, 1)), np.ones((20, 1)), t, t)
    low = _png(plot_traces([tr], tmp_path / "a.png", dpi=100))
    high = _png(plot_traces([tr], tmp_path / "b.png", dpi=200))
    assert high.shape[1] == pytest.approx(2 * low.shape[1], rel=0.02)


def test_axes_carry_quantity_and_unit(tmp_path, svg_text):
    from etpc.io.figures import signal_units
    t = np.arange(20) * 0.1
    tr = Trace("proposed", t, np.ones((20, 1)), np.ones((20, 1)), np.ones((20, 1)), t, t)
    for scn, y, u in ((load_scenario("experiment1"), "output y_s [deg]", "applied input ū [V]"),
                      (load_scenario("example1"), "output y_s [–]", "applied input ū [–]")):
        units = signal_units(scn)
        text = _svg_text(plot_traces([tr], tmp_path / "f.svg", "", units["y_scale"],
                                     units["y"], units["u"]))
        assert y in text and u in text and "time t [s]" in text


def test_a_kind_has_one_colour_everywhere_and_the_legend_is_outside(tmp_path, svg_text):
    from etpc.io.figures import KIND_COLOURS
    t = np.arange(20) * 0.1

    def trace(label, level):
        return Trace(label, t, np.ones((20, 1)), level * np.ones((20, 1)),
                     np.ones((20, 1)), t, t)
    a = _svg_text(plot_traces([trace("proposed", 1), trace("nocomp", 2)], tmp_path / "a.svg"))
    b = _svg_text(plot_traces([trace("delay-free", 1), trace("no compensation", 2),
                               trace("proposed", 3)], tmp_path / "b.svg"))
    for text in (a, b):
        assert KIND_COLOURS["proposed"].lower() in text.lower()
        assert KIND_COLOURS["nocomp"].lower() in text.lower()
    assert KIND_COLOURS["delayfree"].lower() in b.lower()
    from etpc.io.figures import _colours
    assert _colours(["delay-free", "v1", "proposed"]) == [
        KIND_COLOURS["delayfree"], "#D55E00", KIND_COLOURS["proposed"]]   # v1: first free


def test_legend_sits_outside_the_axes(tmp_path, monkeypatch):
    import matplotlib.figure
    seen = {}
    real = matplotlib.figure.Figure.savefig

    def spy(fig, *args, **kwargs):
        real(fig, *args, **kwargs)       # draws, so the extents are final
        ax = fig.axes[0]
        renderer = fig.canvas.get_renderer()
        seen["axes"] = ax.get_window_extent(renderer)
        seen["legend"] = ax.get_legend().get_window_extent(renderer)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    t = np.arange(20) * 0.1
    tr = Trace("proposed", t, np.ones((20, 1)), np.ones((20, 1)), np.ones((20, 1)), t, t)
    plot_traces([tr], tmp_path / "l.png")
    assert seen["legend"].x0 >= seen["axes"].x1 - 1      # right of the data area


def test_log_columns_have_units():
    from etpc.io.figures import column_units, unit_suffixed
    from etpc.simulate import LOG_COLUMNS
    tb = column_units(load_scenario("experiment1"))
    assert set(LOG_COLUMNS) <= set(tb)
    assert [unit_suffixed(c, tb[c]) for c in ("t", "y_s", "u", "u_applied", "d_sc", "k")] == \
        ["t_s", "y_s_rad", "u_V", "u_applied_V", "d_sc_samples", "k"]
    ex1 = column_units(load_scenario("example1"))
    assert unit_suffixed("y_s", ex1["y_s"]) == "y_s" and unit_suffixed("t", ex1["t"]) == "t_s"


def test_report_names_each_files_own_scenario(tmp_path, capsys):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    assert main(["simulate", "example1", "--set", "run.duration=2", "--quiet", "--mcap",
                 str(a)]) == 0
    assert main(["simulate", "example2", "--set", "run.duration=1", "--set",
                 "controller.kind=proposed", "--quiet", "--mcap", str(b)]) == 0
    capsys.readouterr()
    assert main(["report", str(a), str(b)]) == 0
    out = capsys.readouterr().out
    assert f"{a}: scenario example1, example1/proposed" in out
    assert f"{b}: scenario example2, example2/proposed" in out
    groups = [line for line in out.splitlines() if line.startswith("scenario ")]
    assert groups == ["scenario example1:", "scenario example2:"]
    table = out.split("scenario example1:")[1]
    assert "a.mcap" in table.split("scenario example2:")[0]
    assert "b.mcap" in table.split("scenario example2:")[1]
    assert main(["report", str(a), str(b), "--json"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert set(js["scenarios"]) == {"example1", "example2"}
    assert js["scenarios"]["example2"]["steps"] == 100
    assert main(["report", str(b), str(a), "--plot", str(tmp_path / "both.png")]) == 2
    assert "different units" in capsys.readouterr().err
