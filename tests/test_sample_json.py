"""The recorder's compiled JSON messages against Python's own encoder, byte for byte."""

import json
import math

import numpy as np

from etpc.io.sample_json import BOOL, FLOAT, SIGNED, Template

_encode = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode


def _python(fields, row):
    """The message Python's json module writes for one row (non-finite numbers as null)."""
    msg = {}
    for (name, kind, entries), value in zip(fields, row):
        if entries is None:
            msg[name] = bool(value) if kind == BOOL else int(value)
        else:
            msg[name] = [float(v) if math.isfinite(v) else None for v in value]
    return _encode(msg).encode()


def test_messages_equal_pythons_json():
    rng = np.random.default_rng(4)
    rows = 400
    # doubles of every magnitude and the edge cases of repr: exponents, -0.0, non-finite
    floats = rng.standard_normal((rows, 3)) * 10.0 ** rng.integers(-320, 309, (rows, 3))
    floats[:12].flat[:36] = [0.0, -0.0, np.nan, np.inf, -np.inf, 1e-05, 1e16, 1e15, 0.0001,
                             123456789012345678.0, 5e-324, 1.7976931348623157e308, 0.1, 0.3,
                             2.5, -1e-7, 1e22, 9007199254740993.0] * 2
    ints = rng.integers(-2**62, 2**62, rows)
    ints[:4] = [0, -1, 2**63 - 1, -2**63]
    messages = [("/a", [("k", SIGNED, None), ("x", FLOAT, 3), ("sent", BOOL, None)]),
                ("/b", [("empty", FLOAT, 0), ("d", SIGNED, None), ("y", FLOAT, 1)])]
    flags = rng.random(rows) < 0.5
    other = ints[::-1].copy()
    columns = {"/a": [ints, floats, flags], "/b": [np.zeros((rows, 0)), other, floats[:, 1]]}
    out = Template(messages).format(columns)
    for r in range(rows):
        assert out[r][0] == _python(messages[0][1], [ints[r], floats[r], flags[r]])
        assert out[r][1] == _python(messages[1][1], [[], other[r], floats[r, 1:2]])
