"""Argument checks shared by the Python API and the scenario loader, in one place.

Each function returns the normalised value or raises ``error`` (``ValueError`` unless the caller
passes its own subclass, e.g. :class:`etpc.model.ModelError`) with one line
``"<name>: expected <what it accepts>, got <value>"``. The caller chooses ``name``: the argument
name in Python (``"sigma"``, ``"dt"``) or the dotted key in TOML (``"trigger.sigma_u"``), so the
same rule reads right in both places.

The rules the toolkit relies on:

* :func:`number` -- a finite real number in a range (bools are not numbers here);
* :func:`whole` -- a whole number in a range;
* :func:`probability` -- a number in [0, 1];
* :func:`sigma` -- a trigger threshold σ >= 0 of (9) and (19);
* :func:`matrix` -- a finite 2-D float array of a given shape (scalars and vectors promoted);
* :func:`positive_definite` -- a symmetric positive definite weight Ω of (9) and (19);
* :func:`delay_bounds` -- declared delay bounds ``[h1, h2]``, ``0 <= h1 <= h2`` (Assumption 3,
  the rule behind (5));
* :func:`choice` -- one of a fixed set of values.

Examples
--------
>>> sigma(0.05, "trigger.sigma_u")
0.05
>>> sigma(-1, "sigma")
Traceback (most recent call last):
...
ValueError: sigma: expected a finite number >= 0, got -1
>>> delay_bounds([1, 4], "network.sc.bounds")
(1, 4)
"""

from __future__ import annotations

import math
import numbers
import reprlib
from collections.abc import Iterable
from typing import Any

import numpy as np

__all__ = ["number", "whole", "probability", "sigma", "matrix", "positive_definite",
           "delay_bounds", "choice", "shown"]

_REPR = reprlib.Repr()  # Python 3.11's Repr takes no keywords
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 3, 6, 6, 6
_REPR.maxstring = _REPR.maxother = 60


def shown(value: Any) -> str:
    """A short one-line ``repr`` of ``value`` for error messages (long or deeply nested values
    are abbreviated with ``...``).

    Examples
    --------
    >>> shown(list(range(100)))
    '[0, 1, 2, 3, 4, 5, ...]'
    """
    return _REPR.repr(value)


def _interval(lo: float, hi: float, lo_open: bool, hi_open: bool) -> str:
    if math.isinf(lo) and math.isinf(hi):
        return ""
    if math.isinf(hi):
        return f" {'>' if lo_open else '>='} {lo:g}"
    if math.isinf(lo):
        return f" {'<' if hi_open else '<='} {hi:g}"
    return f" in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def number(value: Any, name: str, lo: float = -math.inf, hi: float = math.inf, *,
           lo_open: bool = False, hi_open: bool = False,
           error: type[Exception] = ValueError) -> float:
    """A finite real number in ``[lo, hi]`` (ends excluded when ``lo_open``/``hi_open``).

    Parameters
    ----------
    value : object
        An int, a float or a numpy real scalar; ``bool`` is refused.
    name : str
        What the message names: a Python argument or a dotted TOML key.
    lo, hi : float
        Range.
    lo_open, hi_open : bool
        Exclude the end.
    error : type
        Exception class to raise (a ``ValueError`` subclass).

    Returns
    -------
    float

    Examples
    --------
    >>> number(3, "dt", 0, lo_open=True)
    3.0
    >>> number(2**1100, "run.duration")
    Traceback (most recent call last):
    ...
    ValueError: run.duration: expected a finite number, got an integer too large for a float
    """
    what = f"a finite number{_interval(lo, hi, lo_open, hi_open)}"
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise error(f"{name}: expected {what}, got {shown(value)}")
    try:
        v = float(value)
    except OverflowError:
        raise error(f"{name}: expected {what}, got an integer too large for a float") from None
    if not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo) or (hi_open and v == hi):
        raise error(f"{name}: expected {what}, got {shown(value)}")
    return v


def whole(value: Any, name: str, lo: int = 0, hi: int | None = None, *,
          error: type[Exception] = ValueError) -> int:
    """A whole number ``lo <= value <= hi`` (an int or numpy integer; ``bool`` is refused).

    Examples
    --------
    >>> whole(3, "run.seed")
    3
    >>> whole(2.0, "hold", 1)
    Traceback (most recent call last):
    ...
    ValueError: hold: expected a whole number >= 1, got 2.0
    """
    what = f"a whole number >= {lo}" if hi is None else f"a whole number in [{lo}, {hi}]"
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise error(f"{name}: expected {what}, got {shown(value)}")
    v = int(value)
    if v < lo or (hi is not None and v > hi):
        raise error(f"{name}: expected {what}, got {shown(value)}")
    return v


def probability(value: Any, name: str, *, error: type[Exception] = ValueError) -> float:
    """A number in [0, 1].

    Examples
    --------
    >>> probability(0.25, "loss.p")
    0.25
    """
    return number(value, name, 0.0, 1.0, error=error)


def sigma(value: Any, name: str, *, error: type[Exception] = ValueError) -> float:
    """A trigger threshold σ of (9) or (19): a finite number >= 0 (0 is time-triggered).

    Examples
    --------
    >>> sigma(0, "sigma_y")
    0.0
    """
    return number(value, name, 0.0, error=error)


def matrix(value: Any, name: str, rows: int | None = None, cols: int | None = None, *,
           error: type[Exception] = ValueError) -> np.ndarray:
    """A finite 2-D float array, checking its shape.

    Parameters
    ----------
    value : scalar, sequence or array_like
        A scalar becomes a 1x1 matrix; a flat sequence becomes a row when ``rows == 1`` and a
        column otherwise.
    name : str
        What the message names.
    rows, cols : int, optional
        Required shape; ``None`` accepts any.
    error : type
        Exception class to raise.

    Returns
    -------
    numpy.ndarray
        A new two-dimensional float array.

    Examples
    --------
    >>> matrix(2.0, "A").shape
    (1, 1)
    >>> matrix([1, 2], "K", rows=1).shape
    (1, 2)
    >>> matrix([[1, 2]], "C", cols=3)
    Traceback (most recent call last):
    ...
    ValueError: C: expected shape *x3, got 1x2
    """
    try:
        arr = np.array(value, dtype=float)
    except OverflowError:
        raise error(f"{name}: expected a matrix of finite numbers, got an integer too large "
                    "for a float") from None
    except (TypeError, ValueError) as exc:
        raise error(f"{name}: expected a number or a matrix of numbers ({exc})") from None
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        arr = arr.reshape(1, -1) if rows == 1 else arr.reshape(-1, 1)
    elif arr.ndim != 2:
        raise error(f"{name}: expected a matrix, got an array with {arr.ndim} dimensions")
    if arr.size == 0:
        raise error(f"{name}: expected a non-empty matrix")
    if rows is not None and arr.shape[0] != rows or cols is not None and arr.shape[1] != cols:
        want = f"{rows if rows is not None else '*'}x{cols if cols is not None else '*'}"
        raise error(f"{name}: expected shape {want}, got {arr.shape[0]}x{arr.shape[1]}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{name}: entries must be finite")
    return arr


def positive_definite(value: Any, name: str, dim: int, *,
                      error: type[Exception] = ValueError) -> np.ndarray:
    """A symmetric positive definite ``dim x dim`` matrix (a scalar is ``value * I`` only when
    ``dim == 1``), such as the trigger weights Ω_u of (9) and Ω_y of (19).

    Examples
    --------
    >>> positive_definite(2.0, "trigger.omega_y", 1)
    array([[2.]])
    >>> positive_definite([[1, 2], [2, 1]], "omega", 2)
    Traceback (most recent call last):
    ...
    ValueError: omega: expected a symmetric positive definite 2x2 matrix
    """
    arr = matrix(value, name, dim, dim, error=error)
    if not np.allclose(arr, arr.T) or np.min(np.linalg.eigvalsh(arr)) <= 0:
        raise error(f"{name}: expected a symmetric positive definite {dim}x{dim} matrix")
    return arr


def delay_bounds(value: Any, name: str, *, error: type[Exception] = ValueError) -> tuple[int, int]:
    """Declared delay bounds ``(h1, h2)``: two whole numbers with ``0 <= h1 <= h2``.

    These are the bounds of Assumption 3 that the predictor and the design use; when they are
    not declared, (5) derives them from the delay model and the loss cap.

    Examples
    --------
    >>> delay_bounds((0, 0), "bounds")
    (0, 0)
    >>> delay_bounds([3, 1], "ca.bounds")
    Traceback (most recent call last):
    ...
    ValueError: ca.bounds: expected two whole numbers [h1, h2] with 0 <= h1 <= h2, got [3, 1]
    """
    what = "two whole numbers [h1, h2] with 0 <= h1 <= h2"
    items = list(value) if isinstance(value, Iterable) and not isinstance(value, str) else None
    if (items is None or len(items) != 2
            or any(isinstance(h, bool | np.bool_) or not isinstance(h, numbers.Integral)
                   for h in items)
            or not 0 <= items[0] <= items[1]):
        raise error(f"{name}: expected {what}, got {shown(value)}")
    return int(items[0]), int(items[1])


def choice(value: Any, name: str, options: Iterable[Any], *,
           error: type[Exception] = ValueError) -> Any:
    """``value`` if it is one of ``options``.

    Examples
    --------
    >>> choice("deg", "reference.units", ("raw", "rad", "deg"))
    'deg'
    """
    options = tuple(options)
    try:
        ok = value in options
    except TypeError:  # unhashable or incomparable values are simply not among the options
        ok = False
    if not ok or isinstance(value, bool) and not any(o is value for o in options):
        raise error(f"{name}: expected one of {', '.join(map(repr, options))}, got {shown(value)}")
    return value
