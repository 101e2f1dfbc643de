"""Batches of test-bed runs: B MuJoCo Hovers driven by one batch of the compiled controller.

:func:`simulate_testbed_batch` builds, for each scenario, exactly what
:func:`testbed.experiments.simulate_testbed` builds (controller, links, signals, a
:class:`~testbed.plant.HoverPlant` with its own ``MjData``), puts the members that share a
controller into one batch of the compiled loop's state (:mod:`etpc.kernel`, the instance as
leading axis) and advances each member with :func:`testbed.loop.run_hover`: the controller, the
links and the plant adapter are compiled, and MuJoCo's ``mj_step`` is called from compiled
code, so no Python runs per sample. Members run on a thread pool (the compiled loop releases
the GIL; each member touches only its own ``MjData`` and its own rows). One ``MjData`` per
instance measured faster than ``mujoco.rollout`` here: a rollout call per sample costs more
than the sample's own physics (docs/testbed.md). A member's result equals the single run of
its scenario bit for bit.
"""

from __future__ import annotations

import json
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from etpc.runner import build_run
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
    from .experiments import make_plant
    if not scenarios:
        return []
    parts = [build_run(scn, kind) for scn in scenarios]
    plants, first = [], {}
    for scn in scenarios:
        # members with the same [testbed] section share one compiled model (mj_step only
        # reads it) and the constants derived from it
        key = json.dumps([scn["testbed"], scn["plant"]["Ts"]], sort_keys=True, default=repr)
        if key in first:
            plants.append(first[key].twin(scn["plant"]["x0"]))
        else:
            plants.append(first.setdefault(key, make_plant(scn)))
    groups = {}
    for i, p in enumerate(parts):
        groups.setdefault(_group_key(p), []).append(i)
    out = [None] * len(scenarios)
    workers = max(1, min(len(scenarios), threads or os.cpu_count() or 1))
    with ThreadPoolExecutor(workers) as pool:
        for members in groups.values():
            for i, res in zip(members, _run_group([parts[i] for i in members],
                                                  [plants[i] for i in members], pool)):
                out[i] = res
    return out


def _run_group(parts, plants, pool):
    first = parts[0]
    steps = first.signals.steps
    run = prepare_run(first.controller, first.sensor_trigger, [p.sc_link for p in parts],
                      [p.ca_link for p in parts], steps, 2, True)
    w = np.ascontiguousarray([p.signals.omega + p.signals.omega_u for p in parts], dtype=float)
    r = np.ascontiguousarray(first.signals.r, dtype=float)
    hs = plants[0].new_state(len(plants), steps)
    for b, plant in enumerate(plants):
        plant.bind(hs, b)
    args = run.args()
    bound = first.divergence_bound
    stops = list(pool.map(lambda b: plants[b].run_samples(args, w, r, bound, 0, steps, b, hs),
                          range(len(plants))))
    out = [result_of(first.kind, run, b, first.controller, r, w[b], stops[b], True,
                     p.sc_link.name, p.ca_link.name) for b, p in enumerate(parts)]
    for b, (plant, res) in enumerate(zip(plants, out)):
        plant.attach_telemetry(res, hs, b)
    return out
