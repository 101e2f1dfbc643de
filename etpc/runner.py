"""From a validated scenario to the objects of one run, and the runs of a scenario.

The same scenario builds every controller kind against the same network and disturbance
realisations: the links and ω_u are seeded from ``run.seed`` through independent child seeds
(SC link, CA link, disturbance), and delays/losses are drawn per send instant (see
:mod:`etpc.network`). ``delayfree`` replaces both links by ideal ones (no delay, no loss).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import network as nw
from .controller import make_controller
from .event_trigger import EventTrigger
from .model import Gains, ModelError, Plant
from .simulate import LinearPlant, Signals, closed_loop

__all__ = ["plant_from", "gains_from", "links_from", "reseeded", "reseeded_batch", "with_seed",
           "signals_from",
           "unknown_disturbance", "RunParts", "build_run", "simulate_scenario", "simulate_all",
           "steps_of"]


def plant_from(scn):
    """The :class:`Plant` of a scenario (F defaults to B, C_s to C); errors name plant.*."""
    p = scn["plant"]
    try:
        return Plant(A=p["A"], B=p["B"], F=p["B"] if p["F"] is None else p["F"], C=p["C"],
                     Cs=p["C"] if p["Cs"] is None else p["Cs"], Ts=p["Ts"], Aw=p["Aw"],
                     Cw=p["Cw"])
    except ModelError as exc:
        raise ModelError(f"plant.{exc}") from None


def gains_from(scn, plant=None):
    """The :class:`Gains` of a scenario, checked against ``plant`` when given."""
    c = scn["controller"]
    gains = Gains(c["K"], c["L"], None if c["k_w"] == "auto" else c["k_w"])
    if plant is None:
        return gains
    try:
        return gains.checked(plant)
    except ModelError as exc:
        raise ModelError(f"controller.{exc}") from None


def steps_of(scn):
    """Samples in the run; at least one."""
    steps = int(round(scn["run"]["duration"] / scn["plant"]["Ts"]))
    if steps < 1:
        raise ValueError(f"run.duration: must last at least one sample (plant.Ts = "
                         f"{scn['plant']['Ts']} s), got {scn['run']['duration']} s")
    return steps


def _seeds(scn):
    return _children(scn["run"]["seed"])


@lru_cache(maxsize=4096)
def _children(seed):
    """The SC link's, CA link's and disturbance's seeds of ``run.seed``. Spawning costs about
    0.1 ms, which a batch of short runs paid twice per seed; the children are only read
    (generators are built from them), so one tuple serves every caller."""
    return tuple(np.random.SeedSequence(seed).spawn(3))


def links_from(scn, ideal=False):
    """(SC link, CA link) of a scenario; ``ideal``: no delay, no loss (delay-free case)."""
    steps = steps_of(scn)
    out = []
    for name, seed in zip(("sc", "ca"), _seeds(scn)[:2]):
        spec = scn["network"][name]
        if ideal:
            out.append(nw.Link(nw.ConstantDelay(0), nw.NoLoss(), 0, steps, seed, (0, 0), name))
            continue
        bounds = None if spec["bounds"] == "auto" else spec["bounds"]
        out.append(nw.Link(nw.model_from_table(spec["delay"], nw.DELAY_MODELS),
                           nw.model_from_table(spec["loss"], nw.LOSS_MODELS),
                           spec["max_consecutive_losses"], steps, seed, bounds, name))
    return tuple(out)


def reseeded(parts, scn):
    """The seed-dependent parts of ``build_run(scn, kind)``, (SC link, CA link, ω_u), given
    the ``parts`` it built for the same scenario and kind with another ``run.seed``: the
    controller, triggers and signals other than ω_u do not depend on the seed, so a batch
    builds them once.

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> scn = load_scenario("example2", [("run.duration", "5"),
    ...                                  ("disturbance.unknown_amplitude", "0.1")])
    >>> seven = {**scn, "run": {**scn["run"], "seed": 7}}
    >>> sc, ca, omega_u = reseeded(build_run(scn, "proposed"), seven)
    >>> fresh = build_run(seven, "proposed")
    >>> bool((sc.delays == fresh.sc_link.delays).all() and (ca.delays == fresh.ca_link.delays).all()
    ...      and (omega_u == fresh.signals.omega_u).all())
    True
    """
    sc_seed, ca_seed, _ = _seeds(scn)
    return (parts.sc_link.reseeded(sc_seed), parts.ca_link.reseeded(ca_seed),
            unknown_disturbance(scn, parts.plant))


def reseeded_batch(parts, scn, seeds):
    """The seed-dependent parts of ``build_run`` for every seed of a batch, given the
    ``parts`` built for the same scenario and kind (see :func:`reseeded`): the SC and CA links
    as :class:`~etpc.network.Reseeded` batches and w = ω + ω_u as a (B, N, q) array, or
    (1, N, q) when ω_u = 0 and every seed has the same w.

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> scn = load_scenario("example2", [("run.duration", "5")])
    >>> sc, ca, w = reseeded_batch(build_run(scn, "proposed"), scn, [3, 4])
    >>> fresh = build_run(with_seed(scn, 4), "proposed")
    >>> bool((sc.draws(500)[0][1] == fresh.sc_link.delays).all()), w.shape
    (True, (1, 500, 1))
    """
    scns = [with_seed(scn, s) for s in seeds]
    children = [_seeds(one) for one in scns]
    sc = nw.Reseeded(parts.sc_link, tuple(c[0] for c in children))
    ca = nw.Reseeded(parts.ca_link, tuple(c[1] for c in children))
    omega = parts.signals.omega
    if scn["disturbance"]["unknown_amplitude"] == 0:
        return sc, ca, (omega + parts.signals.omega_u)[None]
    return sc, ca, omega[None] + np.array([unknown_disturbance(one, parts.plant)
                                           for one in scns])


def with_seed(scn, seed):
    """The validated scenario ``scn`` with ``run.seed = seed`` (a shallow copy)."""
    return {**scn, "run": {**scn["run"], "seed": int(seed)}}


def _piecewise(steps_spec, t, dim, name):
    out = np.zeros((len(t), dim))
    for start, value in steps_spec:
        v = np.asarray(value, dtype=float).reshape(-1)
        if v.size not in (1, dim):
            raise ValueError(f"{name}: values need {dim} entries, got {v.size}")
        out[t >= start - 1e-12] = v
    return out


def signals_from(scn, plant):
    """Reference r_k, known disturbance ω_k and unknown ω_{u,k} over the run, made a window at
    a time (:meth:`Signals.streamed`); their sizes are checked here, before any run."""
    ref = scn["reference"]
    scale = np.pi / 180 if ref["units"] == "deg" else 1.0

    def window(k0, k1):
        t = np.arange(k0, k1) * plant.Ts
        if ref["kind"] == "constant":
            r = _piecewise([[0.0, ref["value"]]], t, plant.ps, "reference.value")
        elif ref["kind"] == "steps":
            r = _piecewise(ref["steps"], t, plant.ps, "reference.steps")
        else:
            phase = np.mod(t, ref["period"]) < ref["period"] / 2
            r = np.where(phase, ref["amplitude"], -ref["amplitude"])[:, None] * np.ones(plant.ps)
        omega = _piecewise(scn["disturbance"]["steps"], t, plant.q, "disturbance.steps")
        return r * scale, omega, unknown_disturbance(scn, plant, k0, k1)

    window(0, 1)
    return Signals.streamed(steps_of(scn), window)


def unknown_disturbance(scn, plant, k0=0, k1=None):
    """ω_{u,k} of samples k0..k1−1 (default: the whole run): uniform in ±``unknown_amplitude``,
    held ``unknown_hold`` samples, drawn from the disturbance child seed of ``run.seed``.

    The j-th held value is the j-th row of uniform draws from that seed's PCG64 stream, which
    a window reaches by ``advance`` (one 64-bit output per number): every window of a run
    gives the rows of the whole, bit for bit. With amplitude 0 nothing is drawn: ω_u = 0.
    """
    k1 = steps_of(scn) if k1 is None else k1
    dist = scn["disturbance"]
    if dist["unknown_amplitude"] == 0:
        return np.zeros((k1 - k0, plant.q))
    hold = dist["unknown_hold"]
    first, end = k0 // hold, -(-k1 // hold)
    stream = np.random.PCG64(_seeds(scn)[2])
    stream.advance(first * plant.q)
    draws = np.random.Generator(stream).uniform(-1, 1, size=(end - first, plant.q))
    return nw.held(draws * dist["unknown_amplitude"], hold, k0, k1, first)


@dataclass
class RunParts:
    """Everything one run needs (see :func:`simulate_scenario` for how it is run)."""

    kind: str
    plant: Plant
    controller: object
    sensor_trigger: EventTrigger
    sc_link: nw.Link
    ca_link: nw.Link
    signals: Signals
    x0: np.ndarray
    divergence_bound: float


def build_run(scn, kind):
    """Build the parts of one run of ``kind`` from a validated scenario."""
    plant = plant_from(scn)
    sc_link, ca_link = links_from(scn, ideal=(kind == "delayfree"))
    trig = scn["trigger"]
    controller = make_controller(kind, plant, gains_from(scn, plant), sc_link.bounds,
                                 ca_link.bounds, trig["sigma_u"], trig["omega_u"],
                                 scn["controller"]["applied_inputs"])
    sensor = EventTrigger(plant.p, trig["sigma_y"], trig["omega_y"], "y")
    x0 = np.zeros(plant.n) if scn["plant"]["x0"] is None else np.asarray(scn["plant"]["x0"])
    if x0.size != plant.n:
        raise ValueError(f"plant.x0: expected {plant.n} entries, got {x0.size}")
    return RunParts(kind, plant, controller, sensor, sc_link, ca_link, signals_from(scn, plant),
                    x0.reshape(plant.n).astype(float), scn["run"]["divergence_bound"])


def simulate_scenario(scn, kind, observers=(), plant_sim=None, keep_log=True):
    """Run one controller kind of a scenario on the linear plant (or ``plant_sim``).

    ``keep_log=False`` keeps only the summary (memory flat in the duration), unless an
    observer needs the log.
    """
    parts = build_run(scn, kind)
    plant_sim = LinearPlant(parts.plant, parts.x0) if plant_sim is None else plant_sim
    return closed_loop(plant_sim, parts.controller, parts.sensor_trigger, parts.sc_link,
                       parts.ca_link, parts.signals, parts.divergence_bound, observers, kind,
                       keep_log)


def simulate_all(scn, observers_for=None):
    """Every kind listed in ``controller.kind``: {kind: SimResult}."""
    results = {}
    for kind in scn["controller"]["kind"]:
        observers = observers_for(kind) if observers_for else ()
        results[kind] = simulate_scenario(scn, kind, observers)
    return results
