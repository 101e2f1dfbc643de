"""The per-sample CSV log (etpc.io.csvlog): its bytes against Python's csv module writing
``repr`` of the same values, and its readers."""

import csv
import io

import numpy as np
import pytest

from etpc.io import csvlog
from etpc.io.csvlog import write_log_csv

EDGES = [0.0, -0.0, 1.0, -1.0, 0.1, 0.01, 1199.98, 0.30000000000000004, 1e-4, 1e-5, 1.5e-7,
         1e15, 1e16, 1.5e16, 123456789012345678.0, 9007199254740993.0, 1e22, 1e23, 2.0**63,
         5e-324, 2.2250738585072014e-308, 2.225073858507201e-308, 1.7976931348623157e308,
         np.nan, -np.nan, np.inf, -np.inf, 0.5, 2.5, 1e-300, 4.35e-7]


def _floats(rows, rng):
    """Edge values, then doubles from random bit patterns (every exponent), integers, short
    decimals and powers of two and ten with their neighbours."""
    tens = 10.0 ** np.arange(-323, 309)
    twos = np.ldexp(1.0, np.arange(-1074, 1024))
    pool = np.concatenate([
        EDGES, tens, np.nextafter(tens, np.inf), twos, np.nextafter(twos, 0),
        rng.integers(0, 2**64, rows, dtype=np.uint64).view(np.float64),
        rng.integers(-2**53, 2**53, rows).astype(float),
        np.round(rng.standard_normal(rows) * 1000, 3),
        rng.integers(1, 2**52, rows, dtype=np.uint64).view(np.float64)])  # subnormals
    return pool


def _log(rng, rows):
    x = _floats(rows, rng)
    n = len(x)
    ints = rng.integers(-2**63, 2**63 - 1, n, dtype=np.int64, endpoint=True)
    ints[:4] = [0, -1, -2**63, 2**63 - 1]
    return n, {
        "k": np.arange(n),
        "t": np.arange(n) * 0.01,
        "x": x,
        "v": np.stack([rng.permutation(x), -x], axis=1),   # two entries: two columns
        "one": x[::-1, None].copy(),                       # one entry: the plain name
        "i": ints,
        "u": rng.integers(0, 2**64 - 1, n, dtype=np.uint64, endpoint=True),
        "f32": rng.standard_normal(n).astype(np.float32),
        "flag": rng.random(n) < 0.5,
    }


def _expected(log, n):
    """What Python's csv module writes for the repr/str of each value (flags as 0/1)."""
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(["k", "t_s", "x_rad", "v[0]_V", "v[1]_V", "one", "i", "u", "f32", "flag"])
    cols = [log["k"], log["t"], log["x"], log["v"][:, 0], log["v"][:, 1], log["one"][:, 0],
            log["i"], log["u"], log["f32"], log["flag"]]
    py = [c.tolist() for c in cols]
    for r in range(n):
        w.writerow([repr(int(c[r])) if isinstance(c[r], bool) else repr(c[r]) for c in py])
    return buf.getvalue().encode()


@pytest.mark.parametrize("chunk", [csvlog.CHUNK_ROWS, 7])
def test_bytes_equal_csv_module_writing_repr(tmp_path, monkeypatch, chunk):
    monkeypatch.setattr(csvlog, "CHUNK_ROWS", chunk)   # 7: many chunks and a partial last one
    rng = np.random.default_rng(4)
    n, log = _log(rng, 10_000 if chunk > 7 else 300)
    path = write_log_csv(tmp_path / "log.csv", log, list(log),
                         {"t": "s", "x": "rad", "v": "V", "one": "–"})
    assert path.read_bytes() == _expected(log, n)
    assert not list(tmp_path.glob("*.part"))


def test_read_back_bit_for_bit(tmp_path):
    """numpy.loadtxt and csv.DictReader read the log back to the same doubles."""
    rng = np.random.default_rng(5)
    x = _floats(2000, rng)
    log = {"k": np.arange(len(x)), "x": x, "sent": x > 0}
    path = write_log_csv(tmp_path / "log.csv", log, ["k", "x", "sent"])
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    back = table[:, 1]
    same = (back.view(np.uint64) == x.view(np.uint64)) | (np.isnan(back) & np.isnan(x))
    assert same.all() and (table[:, 0] == log["k"]).all() and (table[:, 2] == (x > 0)).all()
    rows = list(csv.DictReader(path.open(newline="")))
    assert [r["sent"] for r in rows[:3]] == [str(int(v)) for v in x[:3] > 0]
    assert np.array_equal(np.array([float(r["x"]) for r in rows]), x, equal_nan=True)


def test_shortest_column_header_only_and_bad_dtype(tmp_path):
    log = {"a": np.arange(5), "b": np.array([0.5, -0.0, 2.0])}
    assert write_log_csv(tmp_path / "s.csv", log, ["a", "b"]).read_bytes() == \
        b"a,b\r\n0,0.5\r\n1,-0.0\r\n2,2.0\r\n"
    empty = {"a": np.zeros(0, int), "b": np.zeros((0, 2))}
    assert write_log_csv(tmp_path / "e.csv", empty, ["a", "b"]).read_bytes() == \
        b"a,b[0],b[1]\r\n"
    wide = [np.longdouble] if np.dtype(np.longdouble).itemsize > 8 else []  # digits lost
    for dtype in [complex, object, *wide]:
        with pytest.raises(TypeError, match="log column of dtype"):
            write_log_csv(tmp_path / "c.csv", {"z": np.zeros(2, dtype)}, ["z"])
    assert not (tmp_path / "c.csv").exists()
