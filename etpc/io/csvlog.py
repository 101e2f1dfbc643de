"""Per-sample CSV logs of a run: one row per sample, every value at full precision.

The file is the one Python's :mod:`csv` module would write for the rows
``[str(v) for v in row]`` (``\\r\\n`` line ends, nothing quoted: the cells are numbers and
the headers are identifiers): floats as their shortest round-trip ``repr`` (``0.01``,
``1e-05``, ``-0.0``, ``nan``, ``inf``), integers as integers, flags as 0/1. Both
:class:`csv.DictReader` and :func:`numpy.loadtxt` (``delimiter=","``, ``skiprows=1``) read it.

Formatting floats is the cost of writing such a log (a 1200 s test-bed run has 1.8 million
cells; Python's ``repr`` took about a third of that ``etpc testbed`` command), so the cells are
formatted by compiled code, :func:`etpc.io.csvfmt.format_rows`, into the same bytes, a chunk of
rows at a time.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from etpc._aot import Entry

__all__ = ["log_columns", "write_log_csv", "CHUNK_ROWS", "FLOAT", "SIGNED", "UNSIGNED",
           "CELL_BYTES"]

#: Rows formatted and written at a time: memory stays bounded whatever the run's length.
CHUNK_ROWS = 8192
#: Column kinds of :func:`etpc.io.csvfmt.format_rows`: what the 64 bits of a cell hold.
FLOAT, SIGNED, UNSIGNED = 0, 1, 2
#: Bytes a cell can take with its separator: ``-1.7976931348623157e+308`` and ``\r\n``.
CELL_BYTES = 26
#: :func:`etpc.io.csvfmt.format_rows` served ahead-of-time compiled (:mod:`etpc._aot`):
#: numba is imported only to build it or when no compiled module can be had.
FORMAT_ROWS = Entry("etpc.io.csvfmt", "format_rows", sources=("etpc.io.csvlog",))


def log_columns(log: Mapping, columns: Sequence[str],
                units: Mapping[str, str] | None = None) -> tuple[list[str], list[np.ndarray]]:
    """Headers and 1-D columns of the log keys ``columns``.

    A vector signal gets one column per entry (``y_s[0]``, ``y_s[1]``, ...; a single entry
    keeps the plain name); ``units`` (log key -> unit, :func:`etpc.io.figures.column_units`)
    suffixes each header with its unit (``y_s_rad``, ``u_V``, ``t_s``).

    Parameters
    ----------
    log : mapping
        Log key -> array of one entry (1-D) or one vector (2-D) per sample.
    columns : sequence of str
        The keys to write, in order.
    units : mapping, optional
        Log key -> unit (``""`` or ``"–"``: none).

    Returns
    -------
    names : list of str
    cols : list of ndarray

    Examples
    --------
    >>> names, cols = log_columns({"k": np.arange(2), "y": np.zeros((2, 2))}, ["k", "y"],
    ...                           {"y": "rad"})
    >>> names, [c.shape for c in cols]
    (['k', 'y[0]_rad', 'y[1]_rad'], [(2,), (2,), (2,)])
    """
    from .figures import unit_suffixed
    units = units or {}
    names, cols = [], []
    for key in columns:
        val = np.asarray(log[key])
        if val.ndim == 1:
            n, c = [key], [val]
        elif val.shape[1] == 1:
            n, c = [key], [val[:, 0]]
        else:
            n, c = [f"{key}[{i}]" for i in range(val.shape[1])], list(val.T)
        names += [unit_suffixed(name, units.get(key, "")) for name in n]
        cols += c
    return names, cols


def _kind(col: np.ndarray) -> int:
    """The :mod:`etpc.io.csvfmt` kind of a column (flags are integers 0/1)."""
    kind = {"f": FLOAT, "i": SIGNED, "u": UNSIGNED, "b": UNSIGNED}.get(col.dtype.kind)
    if kind is None or col.dtype.itemsize > 8:       # long double would lose digits
        raise TypeError(f"log column of dtype {col.dtype}: expected integers, floats (up "
                        f"to 64 bits) or flags")
    return kind


def _bits(col: np.ndarray, kind: int) -> np.ndarray:
    """The 64-bit patterns :func:`etpc.io.csvfmt.format_rows` reads for ``col``."""
    if kind == FLOAT:
        return col.astype(np.float64, copy=False).view(np.uint64)
    if kind == SIGNED:
        return col.astype(np.int64, copy=False).view(np.uint64)
    return col.astype(np.uint64, copy=False)


def write_log_csv(path: str | os.PathLike, log: Mapping, columns: Sequence[str],
                  units: Mapping[str, str] | None = None) -> Path:
    """Write one row per sample of ``log`` to ``path`` (atomically); return the path.

    Columns and headers as :func:`log_columns`; values at full precision (Python's shortest
    round-trip repr), flags as 0/1. Rows are written :data:`CHUNK_ROWS` at a time; a log
    whose arrays differ in length is written up to the shortest.

    Parameters
    ----------
    path : str or Path
        The CSV file; written through :func:`etpc.io.outputs.atomic_open`.
    log, columns, units
        As :func:`log_columns`.

    Returns
    -------
    Path

    Examples
    --------
    >>> import tempfile
    >>> log = {"k": np.arange(3), "t": np.array([0.0, 0.01, -0.0]),
    ...        "sent": np.array([True, False, True])}
    >>> with tempfile.TemporaryDirectory() as d:
    ...     out = write_log_csv(Path(d) / "log.csv", log, ["k", "t", "sent"], {"t": "s"})
    ...     out.read_bytes()
    b'k,t_s,sent\\r\\n0,0.0,1\\r\\n1,0.01,0\\r\\n2,-0.0,1\\r\\n'
    """
    from .outputs import atomic_open
    names, cols = log_columns(log, columns, units)
    kinds = np.array([_kind(c) for c in cols], np.int64)
    rows = min((len(c) for c in cols), default=0)
    chunk = max(1, min(CHUNK_ROWS, rows))
    cells = np.empty((chunk, len(cols)), np.uint64)
    text = np.empty(chunk * len(cols) * CELL_BYTES, np.uint8)
    used = np.zeros(1, np.int64)
    with atomic_open(path, "wb") as fh:
        fh.write((",".join(names) + "\r\n").encode())
        for start in range(0, rows, chunk):
            stop = min(start + chunk, rows)
            for j, (col, kind) in enumerate(zip(cols, kinds)):
                cells[:stop - start, j] = _bits(col[start:stop], kind)
            FORMAT_ROWS(cells[:stop - start], kinds, text, used)
            fh.write(text[:used[0]])
    return Path(path)
