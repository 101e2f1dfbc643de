"""Progress bars for long runs: on a terminal only, after a short delay, never with ``--quiet``.

:func:`progress_bar` is a ``tqdm`` bar that stays silent when its stream (stderr) is not a
terminal, when ``quiet`` is set, or when the work ends within ``delay`` seconds.
:class:`ProgressObserver` drives one over the samples of a closed-loop run
(:func:`etpc.simulate.closed_loop` observer); ``etpc figures`` drives one over its runs.
"""

from __future__ import annotations

import io
import os
import sys

__all__ = ["progress_bar", "ProgressObserver", "DELAY", "FALLBACK_SIZE"]

DELAY = 2.0  # s: shorter work shows no bar at all
FALLBACK_SIZE = (80, 24)  # columns, rows of a terminal that reports no size


def progress_bar(total, desc="", quiet=False, stream=None, delay=DELAY, unit="step"):
    """A ``tqdm`` bar, disabled unless ``stream`` is a terminal and ``quiet`` is false.

    Parameters
    ----------
    total : int
        Number of updates expected.
    desc : str
        Label in front of the bar.
    quiet : bool
        Never show anything.
    stream : file-like, optional
        Where the bar goes (default ``sys.stderr``).
    delay : float
        Seconds before the bar first appears.
    unit : str

    Examples
    --------
    >>> import io
    >>> out = io.StringIO()  # not a terminal: the bar stays silent
    >>> with progress_bar(3, "demo", stream=out) as bar:
    ...     bar.update(3)
    >>> out.getvalue()
    ''
    """
    from tqdm import tqdm
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    enabled = not quiet and isatty is not None and isatty()
    # A terminal that reports 0 x 0 (``script -q -c``, some CI consoles) is still a terminal:
    # tqdm would fit the bar in zero rows and print nothing, so give it a size.
    sized = all(_size(stream))
    return tqdm(total=total, desc=desc, file=stream, disable=not enabled, delay=delay,
                unit=unit, leave=False, dynamic_ncols=sized,
                ncols=None if sized else FALLBACK_SIZE[0],
                nrows=None if sized else FALLBACK_SIZE[1])


def _size(stream) -> tuple[int, int]:
    """(columns, rows) of the terminal behind ``stream``; zeros when it does not say."""
    try:
        return tuple(os.get_terminal_size(stream.fileno()))
    except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
        return 0, 0


class ProgressObserver:
    """Closed-loop observer showing one bar over the samples of a run.

    Parameters
    ----------
    desc : str
        Label of the bar (scenario and variant).
    quiet : bool
    stream : file-like, optional
    delay : float
    """

    needs_log = False  # closed_loop need not keep the per-sample log for it

    def __init__(self, desc="", quiet=False, stream=None, delay=DELAY):
        self.desc = desc
        self.quiet = quiet
        self.stream = stream
        self.delay = delay
        self.bar = None

    def on_start(self, signals, **_):
        self.bar = progress_bar(signals.steps, self.desc, self.quiet, self.stream, self.delay)

    def on_sample(self, k, log):
        self.bar.update(k + 1 - self.bar.n)  # called per sample, or per chunk with its last k

    def on_close(self, result):
        if self.bar is not None:
            self.bar.close()
