"""Scenario fields: :class:`Field` (one scenario key) and the checkers the schemas are built
from.

A checker takes a value as read from TOML and returns it normalised, or raises ``ValueError``
(:func:`etpc.scenario.validate` then words one line with the dotted key and
:attr:`Field.accepts`). The rules themselves are :mod:`etpc.checks`; the factories here
(``_number``, ``_integer``, ``_choice``) and checkers (``_matrix``, ``_bool``, ...) adapt them
to TOML values. :mod:`etpc.scenario` re-exports them for the schemas of other packages
(``etpc.design.schema``, ``etpc.testbed.schema``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import checks

__all__ = ["Field", "Checker"]


@dataclass(frozen=True)
class Field:
    """One scenario key: a checker that returns the normalised value, a default and a doc."""

    check: Callable[[Any], Any]
    default: Any = None
    doc: str = ""
    accepts: str = ""
    required: bool = False


# --- checkers: each returns the normalised value or raises ValueError; the rules themselves
# are in etpc.checks, and validate() words the message with the dotted key and Field.accepts.

Checker = Callable[[Any], Any]


def _number(lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False,
            hi_open: bool = False) -> Checker:
    def check(v: Any) -> float:
        return checks.number(v, "value", lo, hi, lo_open=lo_open, hi_open=hi_open)
    return check


def _integer(lo: int = 0) -> Checker:
    def check(v: Any) -> int:
        return checks.whole(v, "value", lo)
    return check


def _choice(*options: Any) -> Checker:
    def check(v: Any) -> Any:
        return checks.choice(v, "value", options)
    return check


def _matrix(v: Any) -> list[Any]:
    if isinstance(v, bool):
        raise ValueError("a boolean is not a matrix")
    arr = np.array(v, dtype=float)  # OverflowError, ValueError: caught by validate()
    if arr.ndim > 2:
        raise ValueError("more than two dimensions")
    checks.matrix(arr, "value")
    out: list[Any] = arr.tolist()
    return out


def _optional_matrix(v: Any) -> list[Any] | None:
    return None if v is None else _matrix(v)


def _k_w(v: Any) -> Any:
    return v if v == "auto" else _matrix(v)


def _kinds(v: Any) -> list[str]:
    from .controller import KINDS
    kinds = [v] if isinstance(v, str) else v
    if not isinstance(kinds, list) or not kinds:
        raise ValueError
    for k in kinds:
        checks.choice(k, "value", KINDS)
    if len(set(kinds)) != len(kinds):
        raise ValueError
    return kinds


def _bool(v: Any) -> bool:
    if not isinstance(v, bool):
        raise ValueError
    return v


def _string(v: Any) -> str:
    if not isinstance(v, str):
        raise ValueError
    return v


def _bounds(v: Any) -> Any:
    if v == "auto":
        return v
    if not isinstance(v, list):
        raise ValueError
    return list(checks.delay_bounds(v, "value"))


def _delay(v: Any) -> dict[str, Any]:
    """int (constant), [low, high] (uniform) or a table {kind = ..., ...}."""
    from .network import DELAY_MODELS, model_from_table
    if isinstance(v, int) and not isinstance(v, bool):
        v = {"kind": "constant", "value": v}
    elif isinstance(v, list):
        if len(v) != 2:
            raise ValueError
        v = {"kind": "uniform", "low": v[0], "high": v[1]}
    if not isinstance(v, dict):
        raise ValueError
    model_from_table(v, DELAY_MODELS)
    return dict(v)


def _loss(v: Any) -> dict[str, Any]:
    """"none" or a table {kind = "bernoulli"|"gilbert_elliott"|"trace", ...}."""
    from .network import LOSS_MODELS, model_from_table
    if v == "none":
        v = {"kind": "none"}
    if not isinstance(v, dict):
        raise ValueError
    model_from_table(v, LOSS_MODELS)
    return dict(v)


def _times_values(v: Any) -> list[list[Any]]:
    """[[t0, v0], [t1, v1], ...] with increasing times, values scalars or lists."""
    if not isinstance(v, list) or not v:
        raise ValueError
    out = []
    for item in v:
        if not isinstance(item, list) or len(item) != 2:
            raise ValueError
        t = _number(lo=0)(item[0])
        out.append([t, _matrix(item[1])])
    if any(b[0] <= a[0] for a, b in zip(out, out[1:])):
        raise ValueError
    return out
