"""A small TOML writer for validated scenarios (the standard library only reads TOML).

Recordings store the scenario they ran as TOML text, and ``etpc design ccl --out`` writes the
designed scenario with it, so that ``tomllib.loads`` followed by
:func:`etpc.scenario.load_raw` gives the same scenario back. Only what scenarios hold is
supported: tables, arrays, strings, booleans, integers and floats (including ``inf``/``nan``).
TOML has no null, so keys whose value is ``None`` are left out; in a validated scenario
``None`` is always the default, so leaving the key out reads back the same.
"""

from __future__ import annotations

import json
import math
import os
import re
from typing import Any

import numpy as np

__all__ = ["dumps", "write_toml"]

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _string(text: str) -> str:
    # JSON's escapes (\", \\, \n, \u00XX) are valid in a TOML basic string; other characters
    # stay as they are (JSON's surrogate pairs are not valid TOML), except DEL, which TOML
    # requires escaped.
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def _key(key: Any) -> str:
    if not isinstance(key, str):
        raise TypeError(f"TOML keys must be strings, got {key!r}")
    return key if _BARE_KEY.fullmatch(key) else _string(key)


def _value(v: Any) -> str:
    """Inline TOML for one value (arrays and tables inline)."""
    if isinstance(v, np.ndarray):
        v = v.tolist()
    elif isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v if x is not None) + "]"
    if isinstance(v, dict):
        items = ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items() if x is not None)
        return "{" + items + "}" if items else "{}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML: {v!r}")


def _table(table: dict[str, Any], path: list[str], lines: list[str]) -> None:
    subtables = []
    for key, val in table.items():
        if val is None:
            continue
        if isinstance(val, dict):
            subtables.append((key, val))
        else:
            lines.append(f"{_key(key)} = {_value(val)}")
    for key, val in subtables:
        sub_path = path + [_key(key)]
        lines.append("")
        lines.append("[" + ".".join(sub_path) + "]")
        _table(val, sub_path, lines)


def dumps(table: dict[str, Any]) -> str:
    """TOML text of a nested dict.

    Parameters
    ----------
    table : dict
        String keys; values are dicts (written as ``[section]`` tables), lists, strings,
        booleans, numbers or ``None`` (left out).

    Returns
    -------
    str

    Examples
    --------
    >>> import tomllib
    >>> text = dumps({"name": "demo", "run": {"seed": 3, "duration": 1e-05, "x0": None},
    ...               "network": {"sc": {"delay": {"kind": "uniform", "low": 1, "high": 3}}}})
    >>> print(text)
    name = "demo"
    <BLANKLINE>
    [run]
    seed = 3
    duration = 1e-05
    <BLANKLINE>
    [network]
    <BLANKLINE>
    [network.sc]
    <BLANKLINE>
    [network.sc.delay]
    kind = "uniform"
    low = 1
    high = 3
    <BLANKLINE>
    >>> tomllib.loads(text)["network"]["sc"]["delay"]["high"]
    3
    """
    if not isinstance(table, dict):
        raise TypeError(f"table: expected a dict, got {type(table).__name__}")
    lines: list[str] = []
    _table(table, [], lines)
    return "\n".join(lines).lstrip("\n") + "\n"


def write_toml(path: str | os.PathLike[str], table: dict[str, Any], header: str = "") -> None:
    """Write :func:`dumps` of ``table`` to ``path`` atomically; ``header`` lines become comments.

    The text goes to a temporary file created exclusively next to ``path``, which is then
    renamed over it: a reader never sees half a file, and nothing is left on an error.
    """
    text = "".join(f"# {line}\n" for line in header.splitlines()) + dumps(table)
    from .io.outputs import write_text
    write_text(path, text)
