"""The typed scenario: :class:`Scenario`, a tree of frozen dataclasses, one per TOML section.

A :class:`Scenario` is made only from a scenario that :mod:`etpc.scenario` has validated (one
validation for TOML files, ``--set`` overrides and Python callers alike), and
:meth:`Scenario.to_dict` gives that validated dict back unchanged. The dataclasses are the
public, canonical form; the dict is the internal interchange format that the loop, the
recorders and the upper layers read today, and ``Scenario.from_dict(s.to_dict()) == s``.

Field names are the TOML keys, with one exception: the sampling period is ``plant.dt`` in
Python (python-control's name) and ``plant.Ts`` in TOML; ``PlantSection.Ts`` is an alias.
Values are immutable: matrices are tuples of tuples, tables are read-only mappings.

Sections registered by other packages (``design``, ``testbed``, ...) stay read-only mappings
in :attr:`Scenario.extensions`, keyed by section name, so the core never names them.

Examples
--------
>>> s = Scenario.load("example2", {"trigger.sigma_u": 0.05})
>>> s.trigger.sigma_u, s.plant.dt, s.network.sc.delay["kind"]
(0.05, 0.01, 'uniform')
>>> Scenario.loads(s.dumps()) == s
True
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import MappingProxyType
from typing import Any

from . import scenario as _scn
from .scenario import Overrides
from .toml_dump import dumps as _toml_dumps
from .toml_dump import write_toml

__all__ = ["Scenario", "PlantSection", "ControllerSection", "TriggerSection", "LinkSection",
           "NetworkSection", "ReferenceSection", "DisturbanceSection", "RunSection"]

Matrix = Any  # a float, or nested tuples of floats, as written in TOML
Table = Mapping[str, Any]


def _freeze(v: Any) -> Any:
    if isinstance(v, list | tuple):
        return tuple(_freeze(x) for x in v)
    if isinstance(v, Mapping):
        return MappingProxyType({k: _freeze(x) for k, x in v.items()})
    return v


def _thaw(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_thaw(x) for x in v]
    if isinstance(v, Mapping):
        return {k: _thaw(x) for k, x in v.items()}
    return v


class _Section:
    """from_dict/to_dict between a validated TOML table and a section dataclass."""

    _toml_names: dict[str, str] = {}  # Python field -> TOML key, where they differ

    @classmethod
    def _from_table(cls, table: Table) -> Any:
        kwargs = {}
        for f in fields(cls):  # type: ignore[arg-type]
            value = table[cls._toml_names.get(f.name, f.name)]
            sub = _SUBSECTIONS.get((cls, f.name))
            kwargs[f.name] = sub._from_table(value) if sub else _freeze(value)
        return cls(**kwargs)

    def _to_table(self) -> dict[str, Any]:
        out = {}
        for f in fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            key = self._toml_names.get(f.name, f.name)
            out[key] = value._to_table() if isinstance(value, _Section) else _thaw(value)
        return out


@dataclass(frozen=True)
class PlantSection(_Section):
    """``[plant]``: the matrices of (1) and (3), the sampling period, x0 (None: default) and
    the unit of the control action (shown on figures and in CSV headers)."""

    A: Matrix
    B: Matrix
    F: Matrix | None
    C: Matrix
    Cs: Matrix | None
    dt: float
    Aw: Matrix | None
    Cw: Matrix | None
    x0: Matrix | None
    input_units: str

    _toml_names = {"dt": "Ts"}

    @property
    def Ts(self) -> float:
        """Alias of :attr:`dt` (the TOML key)."""
        return self.dt


@dataclass(frozen=True)
class ControllerSection(_Section):
    """``[controller]``: the kinds to run, the gains K, ℒ, K_w of (10), (14)."""

    kind: tuple[str, ...]
    K: Matrix
    L: Matrix
    k_w: Matrix | str
    paper_k_w: Matrix | None
    applied_inputs: str


@dataclass(frozen=True)
class TriggerSection(_Section):
    """``[trigger]``: σ and Ω of the triggers (9) (controller) and (19) (sensor)."""

    sigma_u: float
    sigma_y: float
    omega_u: Matrix
    omega_y: Matrix


@dataclass(frozen=True)
class LinkSection(_Section):
    """``[network.sc]`` or ``[network.ca]``: delay and loss models, loss cap, bounds (5)."""

    delay: Table
    loss: Table
    max_consecutive_losses: int
    bounds: tuple[int, int] | str


@dataclass(frozen=True)
class NetworkSection(_Section):
    """``[network]``: the sensor→controller and controller→actuator links."""

    sc: LinkSection
    ca: LinkSection


@dataclass(frozen=True)
class ReferenceSection(_Section):
    """``[reference]``: the set-point r_k of y_s."""

    kind: str
    value: Matrix
    steps: Matrix
    amplitude: float
    period: float
    units: str


@dataclass(frozen=True)
class DisturbanceSection(_Section):
    """``[disturbance]``: ω_k (known dynamics) and ω_{u,k} (unknown, bounded)."""

    steps: Matrix
    unknown_amplitude: float
    unknown_hold: int


@dataclass(frozen=True)
class RunSection(_Section):
    """``[run]``: duration, seed, divergence bound, and the memory (bytes) and wall-time (s)
    budgets a run may ask for (:mod:`etpc.budget`)."""

    duration: float
    seed: int
    divergence_bound: float
    max_memory: float
    max_wall_time: float


_SUBSECTIONS: dict[tuple[type, str], type[_Section]] = {
    (NetworkSection, "sc"): LinkSection, (NetworkSection, "ca"): LinkSection}

#: section name -> dataclass, for the core sections of :data:`etpc.scenario.SCHEMA`
SECTIONS: dict[str, type[_Section]] = {
    "plant": PlantSection, "controller": ControllerSection, "trigger": TriggerSection,
    "network": NetworkSection, "reference": ReferenceSection,
    "disturbance": DisturbanceSection, "run": RunSection}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see the module docstring).

    Build one with :meth:`load` (built-in name or TOML file), :meth:`loads` (TOML text) or
    :meth:`from_dict` (a table as parsed from TOML); all three run the scenario schema of
    :mod:`etpc.scenario` once, and raise :class:`~etpc.scenario.ScenarioError` naming the
    dotted key on bad input.

    Attributes
    ----------
    name, description : str
    plant, controller, trigger, network, reference, disturbance, run : section dataclasses
    extensions : Mapping[str, Mapping]
        Sections registered by other packages (e.g. ``design``, ``testbed``), read-only.
    """

    name: str
    description: str
    plant: PlantSection
    controller: ControllerSection
    trigger: TriggerSection
    network: NetworkSection
    reference: ReferenceSection
    disturbance: DisturbanceSection
    run: RunSection
    extensions: Mapping[str, Table] = field(default_factory=lambda: MappingProxyType({}))

    @classmethod
    def load(cls, name_or_path: str | Path, overrides: Overrides = ()) -> Scenario:
        """Load a built-in scenario or a TOML file, with ``--set``-style overrides.

        Parameters
        ----------
        name_or_path : str or Path
            Built-in name (``etpc list``) or TOML path.
        overrides : mapping or sequence of (dotted TOML key, value)
            Applied before validation; strings are parsed as TOML values, as ``--set`` does.

        Examples
        --------
        >>> Scenario.load("example2", [("run.duration", "2")]).run.duration
        2.0
        """
        return cls._from_validated(_scn.load_scenario(name_or_path, overrides))

    @classmethod
    def loads(cls, text: str, overrides: Overrides = (), name: str = "scenario") -> Scenario:
        """A scenario from TOML text (``name`` is used when the text has no ``name`` key)."""
        return cls.from_dict(_scn.loads_toml(text), overrides, name)

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], overrides: Overrides = (),
                  name: str = "scenario") -> Scenario:
        """A scenario from a table as parsed from TOML (validated here)."""
        return cls._from_validated(_scn.load_raw(raw, overrides, default_name=name))

    @classmethod
    def _from_validated(cls, scn: Mapping[str, Any]) -> Scenario:
        """Wrap a dict that :func:`etpc.scenario.load_scenario` returned (not re-validated)."""
        core = {key: section._from_table(scn[key]) for key, section in SECTIONS.items()}
        ext = {key: _freeze(value) for key, value in scn.items()
               if key not in SECTIONS and key not in ("name", "description")}
        return cls(name=scn["name"], description=scn["description"],
                   extensions=MappingProxyType(ext), **core)

    def to_dict(self) -> dict[str, Any]:
        """The validated scenario dict (a new copy), as :func:`etpc.scenario.load_scenario`
        returns it: what the simulation loop reads."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for key in SECTIONS:
            out[key] = getattr(self, key)._to_table()
        out.update({key: _thaw(value) for key, value in self.extensions.items()})
        return out

    def override(self, overrides: Overrides) -> Scenario:
        """A new scenario with ``overrides`` (dotted TOML keys) applied and validated.

        Examples
        --------
        >>> s = Scenario.load("example2")
        >>> s.override({"plant.Ts": 0.02}).plant.dt, s.plant.dt
        (0.02, 0.01)
        """
        return Scenario.from_dict(self.to_dict(), overrides, self.name)

    def dumps(self) -> str:
        """The scenario as TOML text; :meth:`loads` reads it back to an equal scenario."""
        return _toml_dumps(self.to_dict())

    def dump(self, path: str | Path) -> None:
        """Write :meth:`dumps` to ``path`` (atomically: a temporary file, then a rename)."""
        write_toml(path, self.to_dict())

    def replace(self, **changes: Any) -> Scenario:
        """:func:`dataclasses.replace`, re-validated (e.g. ``s.replace(run=...)``)."""
        changed = dataclasses.replace(self, **changes)
        return Scenario.from_dict(changed.to_dict(), (), changed.name)

