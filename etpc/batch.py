"""Many seeds of one linear scenario in one call of the compiled loop.

:func:`simulate_batch` builds, for every seed, the links and the unknown disturbance ω_u that
:func:`etpc.runner.simulate_scenario` would build for that seed (delays and losses drawn per
send instant from the seed), and runs them all through :func:`etpc.simulate.run_batch`, the
same compiled code as a single run. A seed's results therefore equal ``etpc simulate`` with that
``run.seed``, bit for bit, whatever the other seeds of its batch.
"""

from __future__ import annotations

import numpy as np

from .runner import build_run, reseeded_batch, with_seed
from .simulate import LinkStats, run_batch

__all__ = ["LinkStats", "with_seed", "simulate_batch", "simulate_seeds"]


def simulate_batch(scn, kind, seeds, full_log=False):
    """Run ``kind`` of a linear scenario for every seed at once.

    Parameters
    ----------
    scn : dict
        Validated scenario (:func:`etpc.scenario.load_scenario`); its ``run.seed`` is ignored.
    kind : str
        Controller kind (one of :data:`etpc.controller.KINDS`).
    seeds : sequence of int
        ``run.seed`` of each run.
    full_log : bool
        Keep every column of :data:`etpc.simulate.LOG_COLUMNS` plus ``x`` and ``z_hat``.

    Returns
    -------
    list of SimResult
        One per seed, in order, equal to ``simulate_scenario`` of that seed.

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> scn = load_scenario("example1-varying", [("run.duration", "5")])
    >>> runs = simulate_batch(scn, "proposed", [0, 1, 2])
    >>> [r.summary["steps"] for r in runs]
    [50, 50, 50]
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds: expected at least one seed")
    parts = build_run(with_seed(scn, seeds[0]), kind)
    sc, ca, w = reseeded_batch(parts, scn, seeds)
    x0 = np.tile(parts.x0, (len(seeds), 1))
    return run_batch(parts.controller, parts.sensor_trigger, sc, ca, x0, parts.signals.r, w,
                     parts.divergence_bound, kind, full_log)


def simulate_seeds(scn, kind, seeds, full_log=False):
    """Runs of ``kind`` for every seed (:func:`simulate_batch`)."""
    return simulate_batch(scn, kind, seeds, full_log)
