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


def _bar_on_a_pty(rows, cols):
    """What a child process's bar prints to a pseudo-terminal of size rows x cols."""
    import fcntl
    import os
    import pty
    import struct
    import subprocess
    import sys
    import termios
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
    code = ("from etpc.io.progress import progress_bar\n"
            "with progress_bar(5, 'demo', delay=0) as bar:\n"
            "    bar.update(5)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdin=slave, stderr=slave,
                            stdout=subprocess.DEVNULL)
    os.close(slave)
    out = b""
    try:
        while chunk := os.read(master, 4096):
            out += chunk
    except OSError:  # EIO once the child has gone
        pass
    proc.wait(timeout=60)
    os.close(master)
    return out.decode(errors="replace")


def test_bar_shows_on_any_terminal_even_one_of_size_zero():
    for rows, cols in ((24, 80), (0, 0)):
        shown = _bar_on_a_pty(rows, cols)
        assert "demo" in shown and "/5" in shown, (rows, cols, shown)
