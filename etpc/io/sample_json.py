"""Per-sample JSON messages of a recording, formatted many samples at a time.

A :class:`Template` lays out one sample's messages (topic, then its fields: a name and the
number of entries, or ``None`` for a scalar) as fixed text and cells; :meth:`Template.format`
fills it for a block of samples by compiled code (:func:`etpc.io.jsonfmt.format_messages`) and
returns each message as the bytes ``json.JSONEncoder(separators=(",", ":")).encode`` gives the
same dict, with a non-finite number written as ``null``.

Examples
--------
>>> import json
>>> tpl = Template([("/a", [("k", SIGNED, None), ("x", FLOAT, 2)]),
...                 ("/b", [("sent", BOOL, None)])])
>>> block = tpl.format({"/a": [np.arange(2), np.array([[0.5, np.nan], [1e-05, 2.0]])],
...                     "/b": [np.array([True, False])]})
>>> block[1]
[b'{"k":1,"x":[1e-05,2.0]}', b'{"sent":false}']
>>> json.loads(block[0][0])
{'k': 0, 'x': [0.5, None]}
"""

from __future__ import annotations

import numpy as np

from etpc._aot import Entry

from .csvlog import CELL_BYTES

__all__ = ["Template", "FLOAT", "SIGNED", "BOOL", "FORMAT_MESSAGES"]

#: Cell kinds of :func:`etpc.io.jsonfmt.format_messages`.
FLOAT, SIGNED, BOOL = 0, 1, 2
#: :func:`etpc.io.jsonfmt.format_messages` served ahead-of-time compiled (:mod:`etpc._aot`).
FORMAT_MESSAGES = Entry("etpc.io.jsonfmt", "format_messages",
                        sources=("etpc.io.sample_json", "etpc.io.csvfmt", "etpc.io.csvlog"))


class Template:
    """The messages of one sample: ``[(topic, [(field, kind, entries or None), ...]), ...]``.

    ``kind`` is :data:`FLOAT`, :data:`SIGNED` or :data:`BOOL`; ``entries`` is the length of a
    list field (0 allowed) and ``None`` a scalar one.
    """

    def __init__(self, messages):
        self.topics = [topic for topic, _ in messages]
        self._fields = [fields for _, fields in messages]
        pieces, splits, kinds = [b""], [], []
        for m, (_, fields) in enumerate(messages):
            if m:
                splits.append((len(pieces) - 1, len(pieces[-1])))
            for f, (name, kind, entries) in enumerate(fields):
                pieces[-1] += ("{" if f == 0 else ",").encode() + f'"{name}":'.encode()
                if entries is None:
                    kinds.append(kind)
                    pieces.append(b"")
                    continue
                pieces[-1] += b"["
                for i in range(entries):
                    if i:
                        pieces[-1] += b","
                    kinds.append(kind)
                    pieces.append(b"")
                pieces[-1] += b"]"
            pieces[-1] += b"}"
        self._kinds = np.array(kinds, np.int64)
        self._text = np.frombuffer(b"".join(pieces), np.uint8).copy()
        self._starts = np.cumsum([0] + [len(p) for p in pieces]).astype(np.int64)
        self._splits = np.full(len(pieces), -1, np.int64)
        for piece, offset in splits:
            self._splits[piece] = offset
        self._row_bytes = len(self._text) + CELL_BYTES * len(kinds)
        self._out = np.zeros(0, np.uint8)  # reused from block to block
        self._bounds = np.zeros(0, np.int64)

    def format(self, columns):
        """Each sample's messages as bytes, in template order: ``columns`` maps each topic to
        its fields' values for the block, one row per sample (1-D for a scalar field, rows x
        entries for a list)."""
        first = np.asarray(columns[self.topics[0]][0])
        rows = len(first)
        cells = np.empty((rows, len(self._kinds)), np.uint64)
        col = 0
        for topic, fields in zip(self.topics, self._fields):
            for (_, kind, entries), values in zip(fields, columns[topic]):
                width = 1 if entries is None else entries
                target = cells[:, col:col + width]
                target[...] = np.reshape(values, (rows, width)).astype(
                    np.float64 if kind == FLOAT else np.int64, copy=False).view(np.uint64)
                col += width
        need = rows * self._row_bytes
        if len(self._out) < need:
            self._out = np.zeros(need, np.uint8)
        if len(self._bounds) < rows * len(self.topics) + 1:
            self._bounds = np.zeros(rows * len(self.topics) + 1, np.int64)
        FORMAT_MESSAGES(cells, self._kinds, self._text, self._starts, self._splits, self._out,
                        self._bounds)
        count = len(self.topics)
        ends = self._bounds[:rows * count + 1].tolist()
        data = self._out[:ends[-1]].tobytes()
        return [[data[ends[i]:ends[i + 1]] for i in range(r * count, (r + 1) * count)]
                for r in range(rows)]
