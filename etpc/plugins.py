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
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from importlib import metadata
from types import ModuleType
from typing import Any

__all__ = ["GROUPS", "modules", "engine"]

GROUPS = ("etpc.commands", "etpc.schema", "etpc.engines")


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
    for ep in _entry_points("etpc.engines"):
        if ep.name == name:
            try:
                return ep.load()
            except ModuleNotFoundError:
                return None
    return None
