"""Compiled JSON formatting of per-sample messages: the bytes Python's :mod:`json` gives them.

:func:`format_messages` fills a template, row after row: fixed text (keys, brackets, commas)
between the cells of the row, each cell a double (Python's ``repr``, the shortest round trip, by
:mod:`etpc.io.csvfmt`'s Ryū, or ``null`` when not finite), a signed integer or a boolean. One
row is one sample; the template holds several messages back to back, and the places where one
message ends and the next begins are given, so that each message comes out as its own bytes.
:class:`etpc.io.recording.McapRecorder` formats the per-sample topics of a chunk of samples
this way; Python's encoder cost about 6 µs per message.

Imported only to compile (it imports numba): :data:`etpc.io.sample_json.FORMAT_MESSAGES` serves
it ahead-of-time compiled (:mod:`etpc._aot`); the cell kinds are defined there.
"""

from __future__ import annotations

import numpy as np

from etpc._jit import jit

from .csvfmt import _put_float, _put_uint
from .sample_json import BOOL, FLOAT

__all__ = ["format_messages"]

_U = np.uint64
_NULL = np.frombuffer(b"null", np.uint8).copy()
_TRUE = np.frombuffer(b"true", np.uint8).copy()
_FALSE = np.frombuffer(b"false", np.uint8).copy()


@jit
def _put_word(out, pos, word):
    for i in range(word.shape[0]):
        out[pos + i] = word[i]
    return pos + word.shape[0]


@jit
def _finite(bits):
    return (bits >> _U(52)) & _U(0x7FF) != _U(0x7FF)


@jit
def format_messages(cells, kinds, text, starts, splits, out, bounds):
    """Write each row of ``cells`` into ``out`` as ``text[0] cell[0] text[1] ... text[n]``.

    ``cells`` (rows x n, 64-bit patterns) holds doubles, signed integers or booleans as
    ``kinds[j]`` says (:data:`etpc.io.sample_json.FLOAT`, ``SIGNED``, ``BOOL``); text piece i
    is ``text[starts[i]:starts[i + 1]]`` (n + 1 pieces). A message ends ``splits[i]`` bytes
    into piece i (−1: none does there; the last piece ends the last message). ``bounds``
    (rows x messages + 1) receives where each message begins, row after row, and where the
    last one ends; ``out`` needs the template's text plus ``CELL_BYTES``
    (:mod:`etpc.io.csvlog`) bytes per cell for each row.

    Examples
    --------
    Through :data:`etpc.io.sample_json.FORMAT_MESSAGES`, which serves it compiled:

    >>> from etpc.io.sample_json import BOOL, FLOAT, FORMAT_MESSAGES, SIGNED
    >>> text = np.frombuffer(b'{"k":,"x":[,]}{"b":}', np.uint8)
    >>> starts, splits = np.array([0, 5, 11, 12, 19, 20]), np.array([-1, -1, -1, 2, -1])
    >>> cells = np.array([[7, 0, 0, 1]], np.uint64)
    >>> cells[0, 1:3] = np.array([0.1, np.inf]).view(np.uint64)
    >>> kinds = np.array([SIGNED, FLOAT, FLOAT, BOOL])
    >>> out, bounds = np.zeros(200, np.uint8), np.zeros(3, np.int64)
    >>> FORMAT_MESSAGES(cells, kinds, text, starts, splits, out, bounds)
    >>> [out[a:b].tobytes() for a, b in zip(bounds[:-1], bounds[1:])]
    [b'{"k":7,"x":[0.1,null]}', b'{"b":true}']
    """
    rows, n = cells.shape
    pos = 0
    m = 0
    for r in range(rows):
        bounds[m] = pos
        m += 1
        for i in range(n + 1):
            for j in range(starts[i], starts[i + 1]):
                if j - starts[i] == splits[i]:
                    bounds[m] = pos
                    m += 1
                out[pos] = text[j]
                pos += 1
            if i == n:
                break
            bits = cells[r, i]
            kind = kinds[i]
            if kind == FLOAT and _finite(bits):
                pos = _put_float(out, pos, bits)
            elif kind == FLOAT:
                pos = _put_word(out, pos, _NULL)
            elif kind == BOOL:
                pos = _put_word(out, pos, _TRUE if bits != _U(0) else _FALSE)
            elif (bits >> _U(63)) != _U(0):
                out[pos] = 45
                pos = _put_uint(out, pos + 1, ~bits + _U(1))
            else:
                pos = _put_uint(out, pos, bits)
    bounds[m] = pos
