"""What a scenario will cost, estimated before anything is allocated, and refused past a limit.

Every command that runs a scenario calls :func:`check_budget` right after validation. The
estimate is a list of :class:`Cost` terms, each charged to the scenario key that drives it:

* ``run.duration``: the per-sample log of each kind (kept for ``--log``, ``--plot`` and the
  summary) and the loop's time, ``duration / Ts`` samples per kind;
* ``network.sc.bounds`` (or ``.delay`` / ``.max_consecutive_losses`` under ``auto``): the
  delay-scheduled ESO tables of (14), (16)-(17), one row per SC delay 0..h_2^SC of width
  W = max(h_2^SC, h_2^CA), so they grow as h_2^2 (:mod:`etpc.gain_schedule`);
* the powers A^{-h} of the predictor (11)-(13), which overflow a float for large h_2: refused
  outright, naming the link whose bound asks for them;
* terms that upper layers add (``extra``): MuJoCo steps, video frames, LMI blocks.

The limits are scenario keys, ``run.max_memory`` (bytes) and ``run.max_wall_time`` (seconds of
computation), so ``--set run.max_memory=8e9`` lifts one for a run that really needs it. The
figures are deliberately coarse upper estimates (constants measured on a loaded 2-core
machine); their job is to refuse a run off by orders of magnitude, with one line, before it
starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .network import BLOCK

__all__ = ["Cost", "BudgetError", "run_costs", "check_budget", "link_h2", "human_bytes",
           "human_seconds", "SAMPLE_SECONDS", "PACKET_BYTES", "register_engine_costs",
           "engine_costs"]

#: Seconds per sample of the scalar loop with a short window (measured ~40-60 µs under load).
SAMPLE_SECONDS = 60e-6
#: Seconds per element of a window product (the ESO's [u, ū] window, one product per sample).
WINDOW_SECONDS = 2e-9
#: Seconds per (delay, window lag) entry while the gain schedule is built (a Python loop).
TABLE_SECONDS = 0.7e-6
#: Bytes kept per packet object of a link (at most one per sample and link).
PACKET_BYTES = 160
#: Largest exponent of 10 a float64 holds (about 1.8e308): A^{-h} beyond it overflows.
_MAX_EXP10 = 300.0


_ENGINE_COSTS: dict = {}


def register_engine_costs(engine: str, costs) -> None:
    """Register ``costs(scn, kind) -> list[Cost]``: the extra terms of one run of a sweep
    engine (the test-bed adds its MuJoCo steps), used by ``etpc sweep``."""
    _ENGINE_COSTS[engine] = costs


def engine_costs(engine: str, scn: dict, kind: str) -> list:
    """The terms :func:`register_engine_costs` registered for ``engine`` (none by default)."""
    costs = _ENGINE_COSTS.get(engine)
    return list(costs(scn, kind)) if costs is not None else []


class BudgetError(ValueError):
    """A run whose estimated memory or time is past its limit; the message names the key."""


@dataclass(frozen=True)
class Cost:
    """One term of an estimate.

    Attributes
    ----------
    key : str
        The scenario key (or command-line option) that drives the term.
    memory : float
        Bytes held at the same time.
    seconds : float
        Seconds of computation.
    what : str
        A few words for the refusal line ("1e8 samples x 3 kinds").
    """

    key: str
    memory: float = 0.0
    seconds: float = 0.0
    what: str = ""


def human_bytes(n: float) -> str:
    """``1.5e9`` -> ``'1.5 GB'`` (decimal units).

    Examples
    --------
    >>> human_bytes(2.5e9), human_bytes(512)
    ('2.5 GB', '512 B')
    """
    for unit, scale in (("PB", 1e15), ("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


def human_seconds(s: float) -> str:
    """``7200`` -> ``'2 h'``.

    Examples
    --------
    >>> human_seconds(7200.0), human_seconds(90.0), human_seconds(3e9)
    ('2 h', '1.5 min', '95.1 years')
    """
    for unit, scale in (("years", 3.156e7), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if s >= scale:
            return f"{s / scale:.3g} {unit}"
    return f"{s:.3g} s"


def link_h2(scn: dict, name: str) -> tuple[int, str]:
    """(h_2, key responsible) of link ``name`` ("sc" or "ca"), as :class:`etpc.network.Link`
    will set it: the declared bound, or (5) N + largest delay under ``auto``.

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> link_h2(load_scenario("example2"), "sc")
    (17, 'network.sc.delay')
    """
    from .network import DELAY_MODELS, model_from_table
    spec = scn["network"][name]
    if spec["bounds"] != "auto":
        return int(spec["bounds"][1]), f"network.{name}.bounds"
    hi = int(model_from_table(spec["delay"], DELAY_MODELS).bounds[1])
    n = int(spec["max_consecutive_losses"])
    key = "max_consecutive_losses" if n > hi else "delay"
    return n + hi, f"network.{name}.{key}"


def _dims(scn: dict) -> dict:
    """Plant dimensions from the scenario's matrices (no Plant is built: that may be costly)."""
    p = scn["plant"]
    A, B, C = (np.atleast_2d(np.asarray(p[k], dtype=float)) for k in ("A", "B", "C"))
    n, m = A.shape[0], B.shape[1] if B.ndim == 2 else 1
    F = B if p["F"] is None else np.atleast_2d(np.asarray(p["F"], dtype=float))
    q = F.shape[1]
    r = q if p["Aw"] is None else np.atleast_2d(np.asarray(p["Aw"], dtype=float)).shape[0]
    Cs = C if p["Cs"] is None else np.atleast_2d(np.asarray(p["Cs"], dtype=float))
    return {"n": n, "m": m, "p": C.shape[0], "ps": Cs.shape[0], "q": q, "r": r, "A": A}


def _power_check(A: np.ndarray, h2: int, key: str) -> None:
    """Refuse an h_2 for which A^{-h_2} cannot be represented (the predictor needs it)."""
    if h2 <= 1 or A.shape[0] != A.shape[1]:
        return
    with np.errstate(all="ignore"):
        eig = np.linalg.eigvals(A) if np.all(np.isfinite(A)) else np.array([np.nan])
    small = np.min(np.abs(eig)) if eig.size else 1.0
    if not np.isfinite(small) or small == 0:
        return  # singular or bad A: plant validation names plant.A
    exp10 = -h2 * math.log10(small)
    if exp10 > _MAX_EXP10:
        raise BudgetError(f"{key}: h2 = {h2} samples needs A^-{h2}, about 1e{exp10:.0f}, "
                          f"beyond floating point (1e308); declare a bound below "
                          f"{int(_MAX_EXP10 / max(-math.log10(small), 1e-300))}")


def run_costs(scn: dict, kinds=None, keep_log: bool = True) -> list[Cost]:
    """Cost terms of running ``kinds`` (default every ``controller.kind``) of ``scn`` on the
    linear loop, all kinds' results kept (as ``etpc simulate`` keeps them).

    Parameters
    ----------
    scn : dict
        A validated scenario.
    kinds : sequence of str, optional
    keep_log : bool
        Whether the per-sample log is held in memory.

    Returns
    -------
    list of Cost

    Raises
    ------
    BudgetError
        When a declared delay bound needs powers of A beyond floating point.

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> costs = run_costs(load_scenario("example2"))
    >>> sorted({c.key for c in costs})
    ['network.sc.delay', 'run.duration']
    """
    d = _dims(scn)
    kinds = list(scn["controller"]["kind"] if kinds is None else kinds)
    steps = max(1, int(round(scn["run"]["duration"] / scn["plant"]["Ts"])))
    n, m, nz = d["n"], d["m"], d["n"] + d["r"]
    floats = 4 + 2 * d["ps"] + d["p"] + 3 * m + d["q"] + nz + n + d["ps"] + 3 * d["q"] + 8
    per_sample = 8 * floats + 4 + 2 * PACKET_BYTES
    # each link's delay and loss per send instant, and the reference and disturbance signals
    # (measured: 75 B/sample, example2): held whole with the log, else one block at a time
    drawn = 8 * (4 + 2 * d["ps"] + 2 * d["q"]) + 16
    held = steps if keep_log else min(steps, BLOCK)
    h2 = {name: link_h2(scn, name) for name in ("sc", "ca")}
    for h, key in h2.values():
        _power_check(d["A"], h, key)
    costs = []
    for kind in kinds:
        costs.append(Cost("run.duration", drawn * held + (per_sample * steps if keep_log else 0),
                          steps * SAMPLE_SECONDS, f"{steps:.3g} samples"))
        if kind == "delayfree" or kind == "nocomp":
            continue
        (h_sc, k_sc), (h_ca, k_ca) = h2["sc"], h2["ca"]
        window = max(h_sc, h_ca)
        entries = (h_sc + 1) * nz * window * m
        # U, V, their interleaved product matrix (2 W m wide), the copies made on the way and
        # the schedule loop's temporaries: 56 bytes per entry (52 measured with tracemalloc).
        memory = 56.0 * entries + 8.0 * (h_sc + 1) * (2 * n * n + nz * nz) + 24.0 * h_ca * n * m
        seconds = TABLE_SECONDS * (h_sc + 1) * window + steps * WINDOW_SECONDS * 2 * nz * window
        costs.append(Cost(k_sc if h_sc >= h_ca else k_ca, memory, seconds,
                          f"ESO tables for SC delays 0..{h_sc}, window {window}"))
    return costs


def _limit(scn: dict, key: str) -> float:
    return float(scn["run"][key])


def check_budget(scn: dict, extra=(), kinds=None, keep_log: bool = True) -> list[Cost]:
    """Estimate the run of ``scn`` (plus ``extra`` terms) and refuse it past its limits.

    Parameters
    ----------
    scn : dict
        A validated scenario (its ``run.max_memory`` and ``run.max_wall_time`` are the limits).
    extra : iterable of Cost
        Terms of an upper layer (physics steps, frames, LMI blocks).
    kinds, keep_log
        As in :func:`run_costs`.

    Returns
    -------
    list of Cost
        Every term, for a report.

    Raises
    ------
    BudgetError
        One line: the key of the largest term, the estimate and the limit.

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> scn = load_scenario("example2", [("run.duration", "1e6")])
    >>> try:
    ...     check_budget(scn)
    ... except BudgetError as exc:
    ...     print(str(exc)[:47])
    run.duration: the run needs about 188 GB of mem
    """
    costs = run_costs(scn, kinds, keep_log) + list(extra)
    for field, unit, fmt in (("memory", "max_memory", human_bytes),
                             ("seconds", "max_wall_time", human_seconds)):
        total = sum(getattr(c, field) for c in costs)
        limit = _limit(scn, unit)
        if total <= limit:
            continue
        by_key = {}
        for c in costs:
            by_key.setdefault(c.key, []).append(c)
        key = max(by_key, key=lambda k: sum(getattr(c, field) for c in by_key[k]))
        terms = [c for c in by_key[key] if getattr(c, field) > 0]
        what = terms[0].what if terms else ""
        if len(terms) > 1 and all(c.what == what for c in terms):
            what = f"{len(terms)} kinds x {what}"
        noun = "of memory" if field == "memory" else "of computation"
        raise BudgetError(f"{key}: the run needs about {fmt(total)} {noun} ({what}); "
                          f"run.{unit} is {fmt(limit)} (raise it with --set run.{unit}=...)")
    return costs
