"""Scenarios: TOML files that say everything about a run, validated before anything runs.

A scenario is a TOML table with the sections of :data:`SCHEMA` (plant, controller, trigger,
network.sc, network.ca, reference, disturbance, run, and the sections other packages register
with :func:`register_section`, e.g. ``design`` and ``testbed``). Every key is checked: an
unknown key or a bad value raises :class:`ScenarioError` naming the dotted key and what it
accepts, so a run never starts on a half-valid scenario.

Built-in scenarios are TOML files shipped in ``etpc/scenarios`` and in the folders other
packages add with :func:`register_scenario_dir`.
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from . import checks
from .fields import (  # re-exported: the schemas of etpc.design and etpc.testbed use them
    Field,
    _bounds,
    _choice,
    _delay,
    _integer,
    _k_w,
    _kinds,
    _loss,
    _matrix,
    _number,
    _optional_matrix,
    _string,
    _times_values,
)
from .fields import _bool as _bool

__all__ = [
    "ScenarioError", "Field", "SCHEMA", "load_scenario", "builtin_scenarios", "apply_override",
    "validate", "register_section", "register_scenario_dir", "find_scenario", "schema_rows",
]


class ScenarioError(ValueError):
    """A scenario key that is unknown or has a bad value; the message names the key."""


def _link_section(name: str) -> dict[str, Field]:
    return {
        "delay": Field(_delay, 0, f"transmission delay of each {name} packet, in samples",
                       "a whole number (constant), [low, high] (uniform integers), or "
                       "{kind = \"constant\", value} | {kind = \"uniform\", low, high[, hold]} | "
                       "{kind = \"trace\", values}"),
        "loss": Field(_loss, {"kind": "none"}, f"packet loss on the {name} link",
                      "\"none\" or {kind = \"bernoulli\", p} | {kind = \"gilbert_elliott\", "
                      "p_good_bad, p_bad_good[, loss_good, loss_bad]} | "
                      "{kind = \"trace\", lost = [true/false, ...]}"),
        "max_consecutive_losses": Field(_integer(0), 0, "hard cap N on consecutive lost packets "
                                        "(must be >= 1 for a lossy link)", "a whole number >= 0"),
        "bounds": Field(_bounds, "auto",
                        "declared delay bounds [h1, h2] of Assumption 3; auto: eq. (5)",
                        "\"auto\" or [h1, h2] with 0 <= h1 <= h2"),
    }


Spec = dict[str, Any]  # key -> Field, or key -> nested Spec

SCHEMA: Spec = {
    "name": Field(_string, None, "scenario name", "a string"),
    "description": Field(_string, "", "one line shown by `etpc list`", "a string"),
    "plant": {
        "A": Field(_matrix, None, "state matrix A (n x n), must be invertible", "a matrix",
                   required=True),
        "B": Field(_matrix, None, "input matrix B (n x m)", "a matrix", required=True),
        "F": Field(_optional_matrix, None, "disturbance matrix F (n x q); default B",
                   "a matrix"),
        "C": Field(_matrix, None, "measured output C (p x n)", "a matrix", required=True),
        "Cs": Field(_optional_matrix, None, "controlled output C_s (p_s x n); default C",
                    "a matrix"),
        "Ts": Field(_number(0, lo_open=True), None, "sampling period, s", "a number > 0",
                    required=True),
        "Aw": Field(_optional_matrix, None, "exosystem A_w (r x r); default I_q (steps)",
                    "a matrix"),
        "Cw": Field(_optional_matrix, None, "exosystem C_w (q x r); default I_q", "a matrix"),
        "x0": Field(_optional_matrix, None, "initial plant state; default zeros", "a vector"),
        "input_units": Field(_string, "", "unit of the control action u (and of w), shown on "
                             "plot axes and in CSV headers; empty: dimensionless", "a string"),
    },
    "controller": {
        "kind": Field(_kinds, ["proposed"], "controller kind, or a list of kinds to compare",
                      "\"proposed\", \"nocomp\", \"delayfree\", or a list of them"),
        "K": Field(_matrix, None, "state-feedback gain K (m x n)", "a matrix", required=True),
        "L": Field(_matrix, None, "ESO gain ℒ ((n+r) x p)", "a matrix", required=True),
        "k_w": Field(_k_w, "auto", "disturbance gain K_w; auto: steady-state condition",
                     "\"auto\" or a matrix (m x q)"),
        "paper_k_w": Field(_optional_matrix, None,
                           "the paper's printed K_w, reported beside ours (not used)", "a matrix"),
        "applied_inputs": Field(_choice("oracle", "acknowledged"), "oracle",
                                "where Ω_k's applied inputs come from (docs/theory.md, section 7)",
                                "\"oracle\" or \"acknowledged\""),
    },
    "trigger": {
        "sigma_u": Field(_number(0), 0.0, "σ_u of (9); 0 = time-triggered", "a number >= 0"),
        "sigma_y": Field(_number(0), 0.0, "σ_y of (19); 0 = time-triggered", "a number >= 0"),
        "omega_u": Field(_matrix, 1.0, "Ω_u of (9) (m x m, positive definite)", "a matrix"),
        "omega_y": Field(_matrix, 1.0, "Ω_y of (19) (p x p, positive definite)", "a matrix"),
    },
    "network": {"sc": _link_section("sensor→controller"),
                "ca": _link_section("controller→actuator")},
    "reference": {
        "kind": Field(_choice("constant", "steps", "square"), "constant",
                      "set-point shape for y_s", "\"constant\", \"steps\" or \"square\""),
        "value": Field(_matrix, 0.0, "constant: the set-point", "a number or vector"),
        "steps": Field(_times_values, [[0.0, 0.0]], "steps: [[t, value], ...]",
                       "a list of [time >= 0, value], times increasing"),
        "amplitude": Field(_number(), 0.0, "square: ± amplitude", "a number"),
        "period": Field(_number(0, lo_open=True), 40.0, "square: period, s", "a number > 0"),
        "units": Field(_choice("rad", "deg", "raw"), "raw",
                       "units of the reference values (deg are converted to rad)",
                       "\"raw\", \"rad\" or \"deg\""),
    },
    "disturbance": {
        "steps": Field(_times_values, [[0.0, 0.0]],
                       "known-dynamics component ω_k as steps [[t, value], ...]",
                       "a list of [time >= 0, value], times increasing"),
        "unknown_amplitude": Field(_number(0), 0.0,
                                   "ω_u: uniform random in ±amplitude (seeded)", "a number >= 0"),
        "unknown_hold": Field(_integer(1), 1, "ω_u: samples each random value is held",
                              "a whole number >= 1"),
    },
    "run": {
        "duration": Field(_number(0, lo_open=True), 60.0, "run length, s", "a number > 0"),
        "seed": Field(_integer(0), 0, "seed of every random draw", "a whole number >= 0"),
        "divergence_bound": Field(_number(0, lo_open=True), 1e3,
                                  "stop the run (stable = false) when |x| exceeds it",
                                  "a number > 0"),
        "max_memory": Field(_number(0, lo_open=True), 1e9,
                            "refuse a run whose estimated memory exceeds it, bytes "
                            "(etpc.budget)", "a number > 0"),
        "max_wall_time": Field(_number(0, lo_open=True), 3600.0,
                               "refuse a run whose estimated computation exceeds it, s "
                               "(etpc.budget)", "a number > 0"),
    },
}

_SCENARIO_DIRS = [Path(__file__).parent / "scenarios"]


def register_section(name: str, spec: Spec) -> None:
    """Add a top-level section (dict of :class:`Field`) that other packages understand."""
    SCHEMA[name] = spec


def register_scenario_dir(path: str | Path) -> None:
    """Add a folder of built-in ``*.toml`` scenarios."""
    path = Path(path)
    if path not in _SCENARIO_DIRS:
        _SCENARIO_DIRS.append(path)


def _load_plugins() -> None:
    """Import the ``etpc.schema`` entry points (:mod:`etpc.plugins`), which call
    :func:`register_section` and :func:`register_scenario_dir`; they are light (no MuJoCo, no
    cvxpy)."""
    from . import plugins
    plugins.modules("etpc.schema")


def validate(raw: Any, spec: Spec | None = None, prefix: str = "") -> dict[str, Any]:
    """Return ``raw`` with every key checked and every default filled in.

    Raises
    ------
    ScenarioError
        For the first unknown key or bad value, naming the dotted key.
    """
    spec = SCHEMA if spec is None else spec
    if not isinstance(raw, dict):
        raise ScenarioError(f"{prefix.rstrip('.') or 'scenario'}: expected a table")
    unknown = sorted(set(raw) - set(spec))
    if unknown:
        where = f"under '{prefix.rstrip('.')}'" if prefix else "at the top level"
        raise ScenarioError(f"unknown key '{prefix}{unknown[0]}'; accepted {where}: "
                            f"{', '.join(sorted(spec))}")
    out: dict[str, Any] = {}
    for key, sub in spec.items():
        dotted = prefix + key
        if isinstance(sub, dict):
            out[key] = validate(raw.get(key, {}), sub, dotted + ".")
            continue
        if key not in raw:
            if sub.required:
                raise ScenarioError(f"{dotted}: required; accepts {sub.accepts}")
            out[key] = copy.deepcopy(sub.default)
            continue
        try:
            out[key] = sub.check(raw[key])
        except (ValueError, TypeError, OverflowError, RecursionError):
            raise ScenarioError(f"{dotted}: got {_shown(raw[key])}; accepts {sub.accepts}") \
                from None
    return out


def _shown(value: Any) -> str:
    """Bounded one-line repr: a deeply nested or huge value must not make the message huge."""
    try:
        return checks.shown(value)
    except RecursionError:
        return "a value nested too deeply"


def parse_value(text: str, key: str = "") -> Any:
    """A ``--set`` value: any TOML value (number, string, array, inline table) or a bare word.

    ``key`` names the key in the error raised for a value that cannot be parsed (nested too
    deeply, an integer beyond Python's digit limit).

    Examples
    --------
    >>> parse_value("[1, 2]"), parse_value("steps"), parse_value('"1"')
    ([1, 2], 'steps', '1')
    """
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    except RecursionError:
        raise ScenarioError(f"--set {key}: value {_shown(text)} is nested too deeply") from None
    except ValueError as exc:  # e.g. an integer beyond Python's digit limit
        raise ScenarioError(f"--set {key}: bad value {_shown(text)} ({exc})") from None


def apply_override(raw: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``raw[dotted]`` (creating tables) from a ``--set KEY=VALUE`` string value."""
    keys = dotted.split(".")
    if not all(keys):
        raise ScenarioError(f"--set: bad key {dotted!r}; use dotted names like trigger.sigma_u")
    node = raw
    for key in keys[:-1]:
        nxt = node.setdefault(key, {})
        if not isinstance(nxt, dict):
            raise ScenarioError(f"--set {dotted}: '{key}' is a value, not a table")
        node = nxt
    node[keys[-1]] = parse_value(value, dotted) if isinstance(value, str) else value


def builtin_scenarios() -> dict[str, Path]:
    """Mapping name -> path of every built-in scenario."""
    _load_plugins()
    out: dict[str, Path] = {}
    for folder in _SCENARIO_DIRS:
        for path in sorted(folder.glob("*.toml")):
            out.setdefault(path.stem, path)
    return out


def find_scenario(name_or_path: str | Path) -> Path:
    """Path of a built-in scenario name or of a TOML file."""
    builtins = builtin_scenarios()
    name_or_path = str(name_or_path)
    if name_or_path in builtins:
        return builtins[name_or_path]
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"SCENARIO: no file {name_or_path!r}")
        return path
    raise ScenarioError(f"SCENARIO: {name_or_path!r} is neither a built-in "
                        f"({', '.join(sorted(builtins))}) nor a .toml file")


Overrides = Iterable[tuple[str, Any]] | Mapping[str, Any]


def load_scenario(name_or_path: str | Path, overrides: Overrides = ()) -> dict[str, Any]:
    """Read, override and validate a scenario.

    Parameters
    ----------
    name_or_path : str or Path
        Built-in name (``etpc list``) or TOML path.
    overrides : sequence of (dotted key, value), or a mapping dotted key -> value
        Applied before validation; string values are parsed as TOML values (as ``--set``).

    Returns
    -------
    dict
        The validated scenario, every default filled in; ``scenario["name"]`` is set.
        :class:`etpc.Scenario` is the typed form of the same thing.

    Raises
    ------
    ScenarioError
        One line naming the file or the dotted key: a missing or unreadable file, a file that
        is not UTF-8 TOML, nesting too deep, a bad or unknown key.

    Examples
    --------
    >>> s = load_scenario("example2", [("trigger.sigma_u", "0.1")])
    >>> s["trigger"]["sigma_u"], s["network"]["sc"]["delay"]["kind"]
    (0.1, 'uniform')
    """
    path = find_scenario(name_or_path)
    return load_raw(read_toml(path), overrides, default_name=path.stem)


def read_toml(path: str | Path) -> dict[str, Any]:
    """The table of a TOML file; every way it can fail is a :class:`ScenarioError` naming it."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not a UTF-8 text file (byte {exc.start}); a scenario is "
                            "a TOML file") from None
    return loads_toml(text, str(path))


def loads_toml(text: str, where: str = "scenario") -> dict[str, Any]:
    """Parse TOML text; errors are :class:`ScenarioError` naming ``where``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: not valid TOML ({str(exc).splitlines()[0]})") from None
    except RecursionError:
        raise ScenarioError(f"{where}: arrays or tables nested too deeply") from None
    except ValueError as exc:  # e.g. an integer beyond Python's digit limit
        raise ScenarioError(f"{where}: not a usable TOML file ({exc})") from None


def _pairs(overrides: Overrides) -> list[tuple[str, Any]]:
    items = overrides.items() if isinstance(overrides, Mapping) else overrides
    return [(str(key), value) for key, value in items]


def load_raw(raw: Mapping[str, Any], overrides: Overrides = (),
             default_name: str = "scenario") -> dict[str, Any]:
    """Validate an already-parsed scenario table (see :func:`load_scenario`)."""
    _load_plugins()
    try:
        table = copy.deepcopy(dict(raw))
    except RecursionError:
        raise ScenarioError("scenario: arrays or tables nested too deeply") from None
    for key, value in _pairs(overrides):
        apply_override(table, key, value)
    scn = validate(table)
    scn["name"] = scn["name"] or default_name
    return scn


def schema_rows(spec: Spec | None = None,
                prefix: str = "") -> Iterator[tuple[str, Any, str, str]]:
    """(dotted key, default, accepts, doc) for every key: the README table is made from it."""
    if spec is None:
        _load_plugins()
        spec = SCHEMA
    for key, sub in spec.items():
        if isinstance(sub, dict):
            yield from schema_rows(sub, prefix + key + ".")
        else:
            yield prefix + key, sub.default, sub.accepts, sub.doc
