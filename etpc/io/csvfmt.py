"""Compiled CSV formatting of numbers: the text Python's ``str`` gives each, at C speed.

:func:`format_rows` writes rows of numbers as CSV text into a byte buffer: floats as Python's
``repr`` (the shortest decimal that reads back to the same double, nearest to it when several
are as short, by the Ryū algorithm: Ulf Adams, "Ryū: fast float-to-string conversion", PLDI
2018), laid out as ``repr`` lays it out (``0.01``, ``1e-05``, ``1e+16``, ``-0.0``, ``nan``,
``inf``); integers in decimal. Python's own ``repr`` (David Gay's ``dtoa``) costs about
0.3-1 µs per double, which made writing a 1200 s test-bed log (1.8 million cells) a third of
the command's time.

Imported only to compile (it imports numba): :data:`etpc.io.csvlog.FORMAT_ROWS` serves it
ahead-of-time compiled (:mod:`etpc._aot`); the column kinds and cell size are defined there.
"""

from __future__ import annotations

import numpy as np

from etpc._jit import jit

from .csvlog import FLOAT, SIGNED

__all__ = ["format_rows"]

_U = np.uint64
_M32 = _U(0xFFFFFFFF)
_POW5_BITS = 125  # bits kept of 5^i and of 2^k / 5^i (Ryū's DOUBLE_POW5_(INV_)BITCOUNT)


def _tables():
    """Ryū's tables, exact from Python integers: the top 125 bits of 5^i (i < 326) and
    floor(2^(bitlength(5^q) - 1 + 125) / 5^q) + 1 (q < 342), as (low, high) 64-bit words."""
    split = np.zeros((326, 2), np.uint64)
    inv = np.zeros((342, 2), np.uint64)
    for i in range(342):
        pow5 = 5 ** i
        bits = pow5.bit_length()
        if i < 326:
            top = pow5 >> (bits - _POW5_BITS) if bits > _POW5_BITS else pow5 << (_POW5_BITS - bits)
            split[i] = top & (2**64 - 1), top >> 64
        value = (1 << (bits - 1 + _POW5_BITS)) // pow5 + 1
        inv[i] = value & (2**64 - 1), value >> 64
    return split, inv


_POW5_SPLIT, _POW5_INV_SPLIT = _tables()
_POW10 = np.array([10**i for i in range(20)], np.uint64)
_PAIRS = np.frombuffer("".join(f"{i:02d}" for i in range(100)).encode(), np.uint8).copy()


@jit
def _pow5bits(e):
    """ceil(log2(5^e)) for 0 < e <= 3528 (1 for e = 0)."""
    return ((e * 1217359) >> 19) + 1


@jit
def _log10_pow2(e):
    """floor(log10(2^e)) for 0 <= e <= 1650."""
    return (e * 78913) >> 18


@jit
def _log10_pow5(e):
    """floor(log10(5^e)) for 0 <= e <= 2620."""
    return (e * 732923) >> 20


@jit
def _pow5_factor(value):
    count = 0
    while value % _U(5) == _U(0):
        value //= _U(5)
        count += 1
    return count


@jit
def _umul128(a, b):
    """(low, high) 64-bit words of the 128-bit product of two uint64."""
    a_lo, a_hi = a & _M32, a >> _U(32)
    b_lo, b_hi = b & _M32, b >> _U(32)
    b00, b01, b10, b11 = a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi
    mid1 = b10 + (b00 >> _U(32))
    mid2 = b01 + (mid1 & _M32)
    high = b11 + (mid1 >> _U(32)) + (mid2 >> _U(32))
    return ((mid2 & _M32) << _U(32)) | (b00 & _M32), high


@jit
def _mul_shift(m, low, high, j):
    """(m * (high 2^64 + low)) >> j for 64 < j < 128 (the product has 192 bits)."""
    low0, high0 = _umul128(m, low)
    low1, high1 = _umul128(m, high)
    total = high0 + low1
    if total < high0:
        high1 += _U(1)
    dist = _U(j - 64)
    return (high1 << (_U(64) - dist)) | (total >> dist)


@jit
def _drop_digit(vr, vp, vm):
    """The three candidates without their last decimal digit, and vr's digit removed."""
    return vr // _U(10), vp // _U(10), vm // _U(10), vr % _U(10)


@jit
def _shortest(bits):
    """(digits, exponent) of the shortest decimal digits * 10^exponent that reads back to the
    finite, nonzero double with IEEE bits ``bits`` (sign ignored): Ryū's d2d."""
    mantissa = bits & _U((1 << 52) - 1)
    exponent = np.int64((bits >> _U(52)) & _U(0x7FF))
    if exponent == 0:
        e2 = 1 - 1023 - 52 - 2
        m2 = mantissa
    else:
        e2 = exponent - 1023 - 52 - 2
        m2 = (_U(1) << _U(52)) | mantissa
    accept_bounds = (m2 & _U(1)) == _U(0)     # round-half-even reading takes the bounds
    mv = _U(4) * m2
    mm_shift = _U(1) if (mantissa != _U(0) or exponent <= 1) else _U(0)
    vm_zeros = False
    vr_zeros = False
    if e2 >= 0:
        q = _log10_pow2(e2) - (1 if e2 > 3 else 0)
        e10 = q
        k = _POW5_BITS + _pow5bits(q) - 1
        j = -e2 + q + k
        lo, hi = _POW5_INV_SPLIT[q, 0], _POW5_INV_SPLIT[q, 1]
        vr = _mul_shift(mv, lo, hi, j)
        vp = _mul_shift(mv + _U(2), lo, hi, j)
        vm = _mul_shift(mv - _U(1) - mm_shift, lo, hi, j)
        if q <= 21:
            if mv % _U(5) == _U(0):
                vr_zeros = _pow5_factor(mv) >= q
            elif accept_bounds:
                vm_zeros = _pow5_factor(mv - _U(1) - mm_shift) >= q
            elif _pow5_factor(mv + _U(2)) >= q:
                vp -= _U(1)
    else:
        q = _log10_pow5(-e2) - (1 if -e2 > 1 else 0)
        e10 = q + e2
        i = -e2 - q
        k = _pow5bits(i) - _POW5_BITS
        j = q - k
        lo, hi = _POW5_SPLIT[i, 0], _POW5_SPLIT[i, 1]
        vr = _mul_shift(mv, lo, hi, j)
        vp = _mul_shift(mv + _U(2), lo, hi, j)
        vm = _mul_shift(mv - _U(1) - mm_shift, lo, hi, j)
        if q <= 1:
            vr_zeros = True               # mv has at least q trailing zero bits
            if accept_bounds:
                vm_zeros = mm_shift == _U(1)
            else:
                vp -= _U(1)
        elif q < 63:
            vr_zeros = (mv & ((_U(1) << _U(q)) - _U(1))) == _U(0)
    removed = 0
    last = _U(0)                          # the last digit removed from vr
    if vm_zeros or vr_zeros:             # rare: exact ties and bounds decide the last digit
        while vp // _U(10) > vm // _U(10):
            vm_zeros = vm_zeros and vm % _U(10) == _U(0)
            vr_zeros = vr_zeros and last == _U(0)
            vr, vp, vm, last = _drop_digit(vr, vp, vm)
            removed += 1
        if vm_zeros:
            while vm % _U(10) == _U(0):
                vr_zeros = vr_zeros and last == _U(0)
                vr, vp, vm, last = _drop_digit(vr, vp, vm)
                removed += 1
        if vr_zeros and last == _U(5) and vr % _U(2) == _U(0):
            last = _U(4)                  # an exact tie rounds to even
        up = (vr == vm and (not accept_bounds or not vm_zeros)) or last >= _U(5)
    else:
        while vp // _U(10) > vm // _U(10):
            vr, vp, vm, last = _drop_digit(vr, vp, vm)
            removed += 1
        up = vr == vm or last >= _U(5)
    return vr + (_U(1) if up else _U(0)), e10 + removed


@jit
def _length(value):
    """Decimal digits of ``value`` (1 for 0)."""
    n = 1
    while n < 20 and value >= _POW10[n]:
        n += 1
    return n


@jit
def _put_digits(out, pos, value, width):
    """Write the last ``width`` decimal digits of ``value`` (zero-padded) at ``out[pos:]``,
    two at a time; return the position after them."""
    i = pos + width
    while i - pos >= 2:
        rest = value // _U(100)
        pair = np.int64(value - rest * _U(100)) * 2
        out[i - 2], out[i - 1] = _PAIRS[pair], _PAIRS[pair + 1]
        value = rest
        i -= 2
    if i > pos:
        out[i - 1] = 48 + np.uint8(value % _U(10))
    return pos + width


@jit
def _put_uint(out, pos, value):
    """Write ``value`` in decimal at ``out[pos:]``; return the position after it."""
    return _put_digits(out, pos, value, _length(value))


@jit
def _put_text(out, pos, c0, c1, c2):
    out[pos], out[pos + 1], out[pos + 2] = c0, c1, c2
    return pos + 3


@jit
def _put_float(out, pos, bits):
    """Write the double with IEEE bits ``bits`` as Python's ``repr`` does."""
    negative = (bits >> _U(63)) != _U(0)
    exponent = (bits >> _U(52)) & _U(0x7FF)
    mantissa = bits & _U((1 << 52) - 1)
    if exponent == _U(0x7FF) and mantissa != _U(0):
        return _put_text(out, pos, 110, 97, 110)            # nan, whatever its sign
    if negative:
        out[pos] = 45
        pos += 1
    if exponent == _U(0x7FF):
        return _put_text(out, pos, 105, 110, 102)           # inf
    if exponent == _U(0) and mantissa == _U(0):
        return _put_text(out, pos, 48, 46, 48)              # 0.0
    digits, e10 = _shortest(bits)
    n = _length(digits)
    point = e10 + n                      # value = 0.DIGITS * 10^point
    if point <= -4 or point > 16:        # repr's exponent form: d[.ddd]e[+-]XX
        scale = _POW10[n - 1]
        out[pos] = 48 + np.uint8(digits // scale)
        pos += 1
        if n > 1:
            out[pos] = 46
            pos = _put_digits(out, pos + 1, digits % scale, n - 1)
        e = point - 1
        out[pos], out[pos + 1] = 101, 45 if e < 0 else 43
        e = -e if e < 0 else e
        return _put_digits(out, pos + 2, _U(e), 2 if e < 100 else 3)
    if point <= 0:                       # 0.000ddd
        out[pos], out[pos + 1] = 48, 46
        return _put_digits(out, pos + 2, digits, n - point)
    if point < n:                        # ddd.ddd
        scale = _POW10[n - point]
        pos = _put_digits(out, pos, digits // scale, point)
        out[pos] = 46
        return _put_digits(out, pos + 1, digits % scale, n - point)
    pos = _put_digits(out, pos, digits * _POW10[point - n], point)   # ddd000.0 (< 10^16)
    out[pos], out[pos + 1] = 46, 48
    return pos + 2


@jit
def format_rows(cells, kinds, out, used):
    """Write ``cells`` (rows x columns of 64-bit patterns) as CSV lines into ``out``.

    Column j holds doubles, signed or unsigned integers as ``kinds[j]`` says
    (:data:`etpc.io.csvlog.FLOAT`, ``SIGNED``, ``UNSIGNED``); cells are separated by ``,``
    and rows end with ``\\r\\n``. ``out`` needs ``CELL_BYTES`` (:mod:`etpc.io.csvlog`)
    bytes per cell; ``used[0]`` gets the number of bytes written.

    Examples
    --------
    Through :data:`etpc.io.csvlog.FORMAT_ROWS`, which serves it compiled:

    >>> from etpc.io.csvlog import FLOAT, FORMAT_ROWS, SIGNED
    >>> floats = np.array([[1e-05, 1e16], [-0.0, np.nan]]).view(np.uint64)
    >>> cells = np.column_stack([np.array([7, -3]).view(np.uint64), floats])
    >>> kinds = np.array([SIGNED, FLOAT, FLOAT])
    >>> out, used = np.zeros(cells.size * 26, np.uint8), np.zeros(1, np.int64)
    >>> FORMAT_ROWS(cells, kinds, out, used)
    >>> out[:used[0]].tobytes()
    b'7,1e-05,1e+16\\r\\n-3,-0.0,nan\\r\\n'
    """
    pos = 0
    rows, cols = cells.shape
    for r in range(rows):
        for c in range(cols):
            bits = cells[r, c]
            kind = kinds[c]
            if kind == FLOAT:
                pos = _put_float(out, pos, bits)
            elif kind == SIGNED and (bits >> _U(63)) != _U(0):
                out[pos] = 45
                pos = _put_uint(out, pos + 1, ~bits + _U(1))
            else:
                pos = _put_uint(out, pos, bits)
            if c < cols - 1:
                out[pos] = 44
                pos += 1
        out[pos], out[pos + 1] = 13, 10
        pos += 2
    used[0] = pos
