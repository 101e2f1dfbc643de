"""Progress bars: shown on a terminal, silent otherwise or with --quiet, results unchanged."""

import io

from etpc.io.progress import ProgressObserver, progress_bar
from etpc.runner import simulate_scenario
from etpc.scenario import load_scenario


class FakeTerminal(io.StringIO):
    def isatty(self):
        return True


def _run(observer):
    scn = load_scenario("example2", [("run.duration", "2"), ("controller.kind", "proposed")])
    return simulate_scenario(scn, "proposed", [observer])


def test_bar_on_a_terminal_counts_every_sample():
    term = FakeTerminal()
    obs = ProgressObserver("example2 proposed", stream=term, delay=0)
    res = _run(obs)
    assert "example2 proposed" in term.getvalue() and "/200" in term.getvalue()
    assert obs.bar.n == 200
    assert res.summary == _run(ProgressObserver(quiet=True)).summary


def test_silent_when_not_a_terminal_or_quiet():
    for stream, quiet in ((io.StringIO(), False), (FakeTerminal(), True)):
        _run(ProgressObserver("x", quiet=quiet, stream=stream, delay=0))
        assert stream.getvalue() == ""


def test_short_work_shows_nothing_before_the_delay():
    term = FakeTerminal()
    with progress_bar(10, "quick", stream=term, delay=60) as bar:
        bar.update(10)
    assert term.getvalue() == ""
