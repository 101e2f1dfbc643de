"""Batches of test-bed runs: B MuJoCo Hovers driven by one batch of the compiled controller.

:func:`simulate_testbed_batch` builds, for each scenario, exactly what
:func:`testbed.experiments.simulate_testbed` builds (controller, links, signals, a
:class:`~testbed.plant.HoverPlant` with its own ``MjData``; scenarios that differ only in
``run.seed`` share one controller, those with the same ``[testbed]`` section one compiled
model), puts the members that share a controller into one batch of the compiled loop's state
(:mod:`etpc.kernel`, the instance as leading axis) and advances each member with
:func:`testbed.loop.run_hover`: the controller, the links and the plant adapter are compiled,
and MuJoCo's ``mj_step`` is called from compiled code, so no Python runs per sample. Members
run on a thread pool (the compiled loop releases the GIL; each member touches only its own
``MjData`` and its own rows). One ``MjData`` per instance measured faster than
``mujoco.rollout`` here: a rollout call per sample costs more than the sample's own physics
(docs/testbed.md). A member's result equals the single run of its scenario bit for bit.
"""

from __future__ import annotations

import json
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from etpc.runner import RunParts, build_run, reseeded
from etpc.simulate import prepare_run, result_of

__all__ = ["simulate_testbed_batch"]


def _group_key(parts):
    """What members of one batch must share: the controller's and sensor's constants, link
    bounds and loss caps, the set-point and the run length."""
    c = parts.controller.consts
    arrays = [a for a in c if isinstance(a, np.ndarray)]
    scalars = tuple(v for v in c if not isinstance(v, np.ndarray))
    sensor = parts.sensor_trigger
    links = tuple((lk.bounds, lk.max_consecutive_losses) for lk in (parts.sc_link, parts.ca_link))
    return (parts.kind, scalars, tuple(a.tobytes() for a in arrays),
            tuple(a.shape for a in arrays), sensor.sigma, sensor.omega.tobytes(), links,
            parts.signals.r.tobytes(), parts.divergence_bound)


def simulate_testbed_batch(scenarios: list[dict], kind: str, *,
                           threads: int | None = None) -> list:
    """Run ``kind`` of every scenario on its own MuJoCo Hover, batched.

    Parameters
    ----------
    scenarios : list of dict
        Validated test-bed scenarios (seeds, physical parameters, gains may all differ; members
        with the same controller, triggers, link bounds and set-point share a batch).
    kind : str
        Controller kind.
    threads : int, optional
        Threads advancing members in parallel (default: the machine's cores).

    Returns
    -------
    list of SimResult
        Member i equals ``simulate_testbed(scenarios[i], kind)`` bit for bit (summary and
        log, telemetry included); its links are :class:`~etpc.simulate.LinkStats`.

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> scns = [load_scenario("experiment1", [("run.duration", "2"), ("run.seed", str(s))])
    ...         for s in (0, 1)]
    >>> [r.summary["steps"] for r in simulate_testbed_batch(scns, "proposed")]
    [200, 200]
    """
    if not scenarios:
        return []
    members = _members(scenarios, kind)
    groups = {}
    for i, m in enumerate(members):
        groups.setdefault(m.group, []).append(i)
    out = [None] * len(scenarios)
    workers = max(1, min(len(scenarios), threads or os.cpu_count() or 1))
    with ThreadPoolExecutor(workers) as pool:
        for indices in groups.values():
            for i, res in zip(indices, _run_group([members[i] for i in indices], pool)):
                out[i] = res
    return out


def _key(value) -> str:
    """A string equal for equal validated settings (arrays by value)."""
    return json.dumps(value, sort_keys=True,
                      default=lambda v: v.tolist() if hasattr(v, "tolist") else repr(v))


@dataclass
class _Member:
    parts: RunParts          # the controller, sensor trigger, set-point... (shared by seeds)
    sc_link: object          # this member's own seeded parts: links and w = ω + ω_u
    ca_link: object
    w: np.ndarray
    plant: object            # its own Hover (MjData); the compiled model is shared
    group: tuple             # :func:`_group_key` of ``parts``


def _members(scenarios, kind):
    """What each scenario's run needs. Scenarios that differ only in ``run.seed`` share the
    first one's :func:`~etpc.runner.build_run` (the controller is seed-free) and get their own
    seeded parts, the links and ω_u, exactly as ``build_run`` makes them (as
    :func:`etpc.batch.simulate_batch` does); scenarios with the same ``[testbed]`` section
    share one compiled model (:meth:`~testbed.plant.HoverPlant.twin`)."""
    from .experiments import make_plant
    built, hovers, out = {}, {}, []
    for scn in scenarios:
        seedless = _key({**scn, "run": {**scn["run"], "seed": None}})
        if seedless in built:
            parts, group, hover = built[seedless]
            sc_link, ca_link, omega_u = reseeded(parts, scn)
        else:
            parts = build_run(scn, kind)
            group, hover = _group_key(parts), _key([scn["testbed"], scn["plant"]["Ts"]])
            built[seedless] = parts, group, hover
            sc_link, ca_link, omega_u = parts.sc_link, parts.ca_link, parts.signals.omega_u
        plant = (hovers[hover].twin(scn["plant"]["x0"]) if hover in hovers
                 else hovers.setdefault(hover, make_plant(scn)))
        out.append(_Member(parts, sc_link, ca_link, parts.signals.omega + omega_u, plant, group))
    return out


def _run_group(members, pool):
    first = members[0].parts
    steps = first.signals.steps
    run = prepare_run(first.controller, first.sensor_trigger, [m.sc_link for m in members],
                      [m.ca_link for m in members], steps, 2, True)
    w = np.ascontiguousarray([m.w for m in members], dtype=float)
    r = np.ascontiguousarray(first.signals.r, dtype=float)
    plants = [m.plant for m in members]
    hs = plants[0].new_state(len(plants), steps)
    for b, plant in enumerate(plants):
        plant.bind(hs, b)
    args = run.args()
    bound = first.divergence_bound
    stops = list(pool.map(lambda b: plants[b].run_samples(args, w, r, bound, 0, steps, b, hs),
                          range(len(plants))))
    out = [result_of(first.kind, run, b, first.controller, r, w[b], stops[b], True,
                     m.sc_link.name, m.ca_link.name) for b, m in enumerate(members)]
    for b, (plant, res) in enumerate(zip(plants, out)):
        plant.attach_telemetry(res, hs, b)
    return out
