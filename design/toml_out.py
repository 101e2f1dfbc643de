"""Write a validated scenario back to TOML (used by ``etpc design ccl --out``).

The layout follows :data:`etpc.scenario.SCHEMA`: a schema table becomes a ``[section]``, a
table-valued key (a delay model, a loss model) an inline table. Keys whose value is None (an
unset optional) are left out so the file reloads to the same scenario.
"""

from __future__ import annotations

import json
import math
import os

__all__ = ["toml_value", "scenario_toml", "write_scenario"]


def toml_value(value):
    """One TOML value: number, bool, string, array or inline table.

    Examples
    --------
    >>> toml_value({"kind": "uniform", "low": 1, "high": [2.5, True]})
    '{kind = "uniform", low = 1, high = [2.5, true]}'
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write {value} to TOML")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if hasattr(value, "tolist"):
        return toml_value(value.tolist())
    raise ValueError(f"cannot write {type(value).__name__} to TOML")


def _section(lines, name, table, spec):
    scalars = [(k, v) for k, v in table.items()
               if not isinstance(spec.get(k), dict) and v is not None]
    if scalars:
        lines.append(f"\n[{name}]")
        lines.extend(f"{k} = {toml_value(v)}" for k, v in scalars)
    for k, v in table.items():
        if isinstance(spec.get(k), dict):
            _section(lines, f"{name}.{k}", v, spec[k])


def scenario_toml(scn, header=""):
    """TOML text of a validated scenario ``scn``; ``header`` lines become comments."""
    from etpc.scenario import SCHEMA
    lines = [f"# {line}" for line in header.splitlines()]
    for key, value in scn.items():
        if not isinstance(SCHEMA.get(key), dict) and value is not None:
            lines.append(f"{key} = {toml_value(value)}")
    for key, value in scn.items():
        if isinstance(SCHEMA.get(key), dict):
            _section(lines, key, value, SCHEMA[key])
    return "\n".join(lines) + "\n"


def write_scenario(path, scn, header=""):
    """Write ``scn`` to ``path`` atomically (temporary file, then rename)."""
    text = scenario_toml(scn, header)
    tmp = f"{path}.part"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.replace(tmp, path)
