"""Extension points: how the layers above the core (``etpc.design``, ``etpc.testbed``, or a
third-party package) add commands, scenario sections and sweep engines.

The core never names an upper layer. A package declares its extensions in its own metadata,
under ``[project.entry-points]``, and the core finds them with :mod:`importlib.metadata`:

``etpc.commands``
    a module with ``register(subparsers)`` that adds ``etpc`` subcommands; it must stay light
    (no MuJoCo, no cvxpy) until one of its commands runs.
``etpc.schema``
    a module that calls :func:`etpc.scenario.register_section` (and may call
    :func:`etpc.scenario.register_scenario_dir`) when imported.
``etpc.engines``
    a function ``simulate(scn, kind) -> SimResult`` that ``etpc sweep`` can run instead of the
    linear simulator, named by the entry point (``testbed`` for the MuJoCo test-bed).
``etpc.plants``
    a function ``make_plant(scn) -> plant_sim`` (the :class:`etpc.simulate.LinearPlant`
    interface) that ``etpc node plant --plant NAME`` puts on the real-time sample clock.

An entry point's name starts with the extra its code needs, when there is one: ``design``
(the ``design`` extra), ``testbed.report`` (the ``testbed`` extra). A command that then fails
on a missing third-party module gets one line, ``etpc design needs the design extra: pip
install 'etpc[design]'`` (:func:`missing_extra`), instead of a traceback: a core-only install
(``pip install etpc``) still lists every command.
"""

from __future__ import annotations

import argparse
import functools
import re
from collections.abc import Callable
from importlib import metadata
from types import ModuleType
from typing import Any

__all__ = ["GROUPS", "modules", "engine", "named", "register_commands", "missing_extra",
           "extra_installed"]

GROUPS = ("etpc.commands", "etpc.schema", "etpc.engines", "etpc.plants")
DISTRIBUTION = "etpc"

#: command name -> (extra, hint) for :func:`missing_extra`; the core's own commands that need
#: an extra are listed here, the plugins' ones are added by :func:`register_commands`.
_COMMAND_EXTRAS: dict[str, tuple[str, str]] = {
    "sweep": ("scale", "; or run in this process with --workers 0"),
}


@functools.cache  # a scan of every installed distribution: once per process, not per scenario
def _entry_points(group: str) -> tuple[metadata.EntryPoint, ...]:
    return tuple(sorted(metadata.entry_points(group=group), key=lambda ep: ep.name))


def modules(group: str) -> list[ModuleType]:
    """Import and return every module registered under ``group``, in name order."""
    if group not in GROUPS:
        raise ValueError(f"group: expected one of {', '.join(GROUPS)}, got {group!r}")
    return [ep.load() for ep in _entry_points(group)]


def engine(name: str) -> Callable[..., Any] | None:
    """The sweep engine registered as ``name``, or None when no installed package has one.

    An engine whose package is installed but whose optional dependencies are missing (MuJoCo
    for the test-bed) is also None, so the caller can say what to install.
    """
    return named("etpc.engines", name)


def named(group: str, name: str) -> Callable[..., Any] | None:
    """The object registered as ``name`` in ``group`` (None: none, or its imports fail)."""
    for ep in _entry_points(group):
        if ep.name == name:
            try:
                return ep.load()
            except ModuleNotFoundError:
                return None
    return None


def register_commands(subparsers: argparse._SubParsersAction) -> None:
    """Let every ``etpc.commands`` module add its subcommands, remembering which extras each
    subcommand's entry point declares (for :func:`missing_extra`)."""
    for ep in _entry_points("etpc.commands"):
        before = set(subparsers.choices)
        ep.load().register(subparsers)
        extra = ep.name.split(".")[0]
        if extra in _extras():
            for name in set(subparsers.choices) - before:
                _COMMAND_EXTRAS[name] = (extra, "")


def _extras() -> list[str]:
    """The extras of the installed etpc distribution (``design``, ``testbed``, ...)."""
    try:
        return metadata.metadata(DISTRIBUTION).get_all("Provides-Extra") or []
    except metadata.PackageNotFoundError:  # run from a source tree that is not installed
        return []


def _requirements(extra: str) -> list[str]:
    """Distribution names that ``etpc[extra]`` requires (from the installed metadata)."""
    marker = re.compile(r"""extra\s*==\s*['"]([^'"]+)['"]""")
    names = []
    for req in metadata.requires(DISTRIBUTION) or []:
        spec, _, env = req.partition(";")
        found = marker.search(env)
        if found and found.group(1) == extra:
            match = re.match(r"[A-Za-z0-9][A-Za-z0-9._-]*", spec.strip())
            if match and match.group(0) != DISTRIBUTION:
                names.append(match.group(0))
    return names


def extra_installed(extra: str) -> bool:
    """True when every distribution ``etpc[extra]`` requires is installed."""
    for name in _requirements(extra):
        try:
            metadata.distribution(name)
        except metadata.PackageNotFoundError:
            return False
    return True


def missing_extra(command: str | None, exc: ModuleNotFoundError) -> str | None:
    """The one-line message for ``exc`` raised by ``etpc COMMAND``, or None when it is not a
    missing extra (``exc`` names a module of etpc itself, the command needs no extra, or the
    extra is installed): the caller then lets ``exc`` propagate.

    Examples
    --------
    >>> missing_extra("no-such-command", ModuleNotFoundError("x", name="cvxpy")) is None
    True
    """
    missing = (exc.name or "").split(".")[0]
    if command is None or not missing or missing == "etpc":
        return None
    if command not in _COMMAND_EXTRAS:
        return None
    extra, hint = _COMMAND_EXTRAS[command]
    if extra_installed(extra):
        return None
    return (f"etpc {command} needs the {extra} extra: pip install 'etpc[{extra}]' "
            f"(no module named {missing!r}){hint}")
