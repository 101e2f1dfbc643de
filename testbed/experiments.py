"""Runs of a test-bed scenario: its variants, each controller kind, through ``etpc``'s loop.

Every run is :func:`etpc.runner.simulate_scenario` with a :class:`~testbed.plant.HoverPlant`
as ``plant_sim``: the controller, the links, the trigger and the signals are exactly those of
``etpc simulate`` on the same scenario, only the plant differs (the wiring test swaps the
linear plant (36) back in and compares sample for sample).

A scenario with ``testbed.variants`` runs once per variant (a label and overrides merged over
the scenario, see :mod:`testbed.schema`); runs are keyed by the variant's label, by the
controller kind when there are no variants, and by ``label/kind`` when there are both.
"""

from __future__ import annotations

import copy

from etpc.runner import build_run, simulate_scenario
from etpc.scenario import ScenarioError, validate
from etpc.simulate import closed_loop

__all__ = ["variants", "run_labels", "check_runs", "make_plant", "simulate_testbed",
           "run_experiment"]


def _merged(base, override):
    out = copy.deepcopy(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merged(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def variants(scn):
    """``[(label, scenario)]``: one entry per ``testbed.variants`` item, or ``[(None, scn)]``.

    Each variant's scenario is the base with the overrides merged in, validated again (so a
    bad override is refused before any run, naming ``testbed.variants[i]``).

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> [(label, s["trigger"]["sigma_u"]) for label, s in variants(load_scenario("experiment2"))]
    [('su=0.001,sy=1e-6', 0.001), ('su=0.01,sy=1e-5', 0.01), ('su=0.1,sy=1e-4', 0.1)]
    """
    items = scn["testbed"]["variants"]
    if not items:
        return [(None, scn)]
    out = []
    for i, item in enumerate(items):
        override = {key: val for key, val in item.items() if key != "label"}
        merged = _merged(scn, override)
        merged["testbed"]["variants"] = []
        try:
            checked = validate(merged)
        except ScenarioError as exc:
            raise ScenarioError(f"testbed.variants[{i}] ({item['label']}): {exc}") from None
        checked["name"] = scn["name"]
        out.append((item["label"], checked))
    return out


def run_labels(scn):
    """``[(label, scenario, kind)]`` of every run of a scenario, in the order they run."""
    out = []
    for label, vscn in variants(scn):
        kinds = vscn["controller"]["kind"]
        for kind in kinds:
            key = kind if label is None else (label if len(kinds) == 1 else f"{label}/{kind}")
            out.append((key, vscn, kind))
    return out


def check_runs(scn):
    """Build every run's controller and compile every run's model before any run starts.

    Returns
    -------
    list
        :func:`run_labels` of the scenario.

    Raises
    ------
    ValueError
        The first setting that cannot be used (ScenarioError, TestbedError, ModelError).
    """
    from .model import compile_model
    runs = run_labels(scn)
    for _, vscn, kind in runs:
        build_run(vscn, kind)
        compile_model(vscn["testbed"], vscn["plant"]["Ts"])
    return runs


def make_plant(scn):
    """The MuJoCo Hover of a scenario (``plant.x0``, if given, is (roll, roll rate))."""
    from .plant import HoverPlant
    return HoverPlant(scn["testbed"], scn["plant"]["Ts"], scn["plant"]["x0"])


def simulate_testbed(scn, kind):
    """One kind of a scenario on the MuJoCo Hover: the ``testbed`` sweep engine.

    The log also holds the hover's telemetry, ``motors`` (N, 4) and ``joints`` (N, 3)
    (:meth:`testbed.plant.HoverPlant.attach_telemetry`), for the regression figures.
    """
    parts = build_run(scn, kind)
    plant = make_plant(scn)
    plant.keep_telemetry(parts.signals.steps)
    result = closed_loop(plant, parts.controller, parts.sensor_trigger, parts.sc_link,
                         parts.ca_link, parts.signals, parts.divergence_bound, (), kind)
    plant.attach_telemetry(result)
    return result


def run_experiment(scn, observers_for=None, plant_factory=make_plant, on_result=None):
    """Run every variant and kind of a scenario on the test-bed.

    Parameters
    ----------
    scn : dict
        Validated scenario.
    observers_for : callable, optional
        ``observers_for(scenario, label, plant) -> sequence`` of closed-loop observers of one
        run (scenario: the variant's).
    plant_factory : callable
        ``plant_factory(scenario) -> plant_sim``; default the MuJoCo Hover (the wiring test
        passes the linear plant).
    on_result : callable, optional
        Called with ``(label, SimResult)`` as each run finishes (to save outputs as they come).

    Returns
    -------
    dict
        ``{label: SimResult}`` in run order.
    """
    runs = check_runs(scn)               # a half-valid scenario never starts
    results = {}
    for label, vscn, kind in runs:
        plant = plant_factory(vscn)
        observers = observers_for(vscn, label, plant) if observers_for else ()
        results[label] = simulate_scenario(vscn, kind, observers, plant_sim=plant)
        if on_result is not None:
            on_result(label, results[label])
    return results
