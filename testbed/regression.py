"""Roll-tracking regression on ensembles: calibration, members, the baseline file, the test.

An event-triggered loop under random delays is chaotic: a 1e−6 rad change of the initial roll
flips a trigger decision and every later figure moves. One run's figures therefore say nothing
about a change; their distribution over network realisations does. A regression run:

1. **calibrates once** (:func:`calibrate`): ``--update`` resolves the mixer scale, the pitch/yaw
   hold gains and K_w to numbers and stores every scenario value with them, so a candidate
   meets a physical change the way hardware calibrated last month would;
2. runs an **ensemble** per run of each scenario (:func:`member_scenarios`): member = one seed
   of the network realisation (``run.seed``) plus an initial-state jitter of
   :data:`JITTER` rad and rad/s (0.013 encoder counts); the baseline holds :data:`JITTERS`
   jittered runs per seed, the candidate one fresh jitter per seed;
3. **pairs by seed**: d_s = candidate_s − mean of the baseline's runs of seed s, which cancels
   the spread between realisations (the links draw delays per send instant, so a seed keeps
   its delays when a trigger flips);
4. tests every figure of :data:`testbed.metrics.METRICS` of every run with a paired t-test on
   d_s of the minimum-effect null |mean d| <= :data:`MARGIN` × the baseline mean (so numerical
   noise of a deterministic figure is not a change) and **Holm's step-down** over all of them
   at family-wise level :data:`ALPHA` (valid under any dependence between figures);
   docs/testbed.md gives the reasons and the measured false-alarm rate.

All ensemble runs go through :func:`_run_members`.
"""

from __future__ import annotations

import copy
import hashlib
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from .metrics import METRICS, run_metrics

__all__ = ["ALPHA", "JITTERS", "JITTER", "DEFAULT_SCENARIOS", "FORMAT", "calibrate",
           "jitter", "member_scenarios", "ensemble", "model_hash", "versions",
           "MARGIN", "RESOLUTION", "margin", "make_baseline", "paired_test", "holm", "mde",
           "Row", "compare_run", "decide", "sd_within", "mean_ci"]

ALPHA = 0.01          # family-wise false-alarm rate of one regress run
JITTERS = 4           # baseline runs per seed (1 + 3 would do as well; all are jittered)
JITTER = 1e-5         # rad and rad/s, uniform ±: 0.013 encoder counts
POWER = 0.8           # power at which the minimum detectable effect is quoted
MARGIN = 1e-3         # smallest change of interest, fraction of the baseline mean (numerics)
# absolute floors of the margin: what the rig or the physics cannot resolve. Overshoot: one
# encoder count (7.7e-4 rad) is 0.44 % of a 10 deg step; a systematic 7e-6 rad initial offset
# moved the proposed controller's first overshoot by 0.18 points in every seed alike.
# Excursions: the 5 ms Euler step's own error: RK4 at the same step moves experiment 3's
# pitch and yaw excursions by up to 3.1e-5 rad (0.04 encoder counts); unexcited pitch and
# yaw move by 1e-13 rad (docs/testbed.md).
RESOLUTION = {"overshoot": 0.5, "pitch_excursion": 5e-5, "yaw_excursion": 5e-5}
DEFAULT_SCENARIOS = ("experiment1", "experiment2", "experiment3")
FORMAT = 1


def calibrate(scn: dict, kind: str) -> dict:
    """The scenario of one run with its calibration resolved to numbers.

    ``testbed.mixer_scale``, ``testbed.pitch_gain``, ``testbed.yaw_gain`` (the axis gains the
    hold loops are tuned for) and ``controller.k_w`` become the values the current model and
    controller give; everything else is kept.

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> cal = calibrate(load_scenario("experiment1"), "proposed")
    >>> round(cal["testbed"]["mixer_scale"], 5), cal["controller"]["k_w"]
    (0.23586, [[-1.2486...]])
    """
    from etpc.runner import build_run

    from .experiments import make_plant
    plant = make_plant(scn)
    out = copy.deepcopy(scn)
    tb = out["testbed"]
    tb["mixer_scale"] = float(plant.mixer.scale)
    for axis, gain in plant.hold_gains.items():
        tb[f"{axis}_gain"] = float(gain)
    out["controller"]["k_w"] = np.asarray(build_run(scn, kind).controller.k_w).tolist()
    return out


def jitter(seed: int, index: int) -> np.ndarray:
    """Initial (roll, roll rate) jitter of member ``(seed, index)``, uniform in ±:data:`JITTER`.

    Examples
    --------
    >>> bool(np.all(np.abs(jitter(3, 0)) <= JITTER)), bool(np.any(jitter(3, 0) != jitter(3, 1)))
    (True, True)
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(index), 9]))
    return rng.uniform(-JITTER, JITTER, 2)


def member_scenarios(scn: dict, seeds: Sequence[int], index: int) -> list[dict]:
    """One scenario per seed: ``run.seed`` = seed, ``plant.x0`` = x0 + :func:`jitter`."""
    x0 = np.zeros(2) if scn["plant"]["x0"] is None else np.ravel(scn["plant"]["x0"])
    out = []
    for seed in seeds:
        member = copy.deepcopy(scn)
        member["run"]["seed"] = int(seed)
        member["plant"]["x0"] = (x0 + jitter(seed, index)).tolist()
        out.append(member)
    return out


def _run_members(scenarios: list[dict], kind: str) -> list:
    """Every ensemble run, on the batched test-bed.

    Member i is the :class:`SimResult` of ``simulate_testbed(scenarios[i], kind)`` bit for
    bit, telemetry (``log["motors"]``, ``log["joints"]``) included
    (:func:`testbed.batch.simulate_testbed_batch`).
    """
    from .batch import simulate_testbed_batch
    return simulate_testbed_batch(scenarios, kind)


def ensemble(scn: dict, kind: str, seeds: Sequence[int],
             indices: Sequence[int]) -> dict[str, np.ndarray]:
    """Figures of every member: ``{metric: array (len(seeds), len(indices))}`` and ``stable``."""
    members = [(i, s) for i in indices for s in member_scenarios(scn, seeds, i)]
    results = _run_members([s for _, s in members], kind)
    figs = [run_metrics(res, s) for res, (_, s) in zip(results, members)]
    shape = (len(indices), len(seeds))
    out = {name: np.array([f[name] for f in figs], dtype=float).reshape(shape).T
           for name in (*METRICS, "stable")}
    out["stable"] = out["stable"].astype(bool)
    return out


def model_hash(tb: dict) -> str:
    """SHA-256 of the model's MJCF as MuJoCo reads it (includes resolved), before any key."""
    import mujoco

    from .model import model_path
    xml = mujoco.MjSpec.from_file(str(model_path(tb))).to_xml()
    return hashlib.sha256(xml.encode()).hexdigest()


def versions() -> dict[str, str]:
    """Versions of what a run depends on."""
    import mujoco
    import scipy

    from etpc._version import __version__
    return {"etpc": __version__, "mujoco": mujoco.__version__, "numpy": np.__version__,
            "scipy": scipy.__version__, "python": platform.python_version()}


def _round(a):
    return [[None if not np.isfinite(v) else float(f"{v:.9g}") for v in row] for row in a]


def make_baseline(runs: list[tuple], seeds: Sequence[int],
                  progress: Callable[[str], None] | None = None) -> dict:
    """The baseline of calibrated runs ``[(scenario name, label, kind, scenario)]``.

    Returns
    -------
    dict
        JSON-ready: format, creation time, α, versions, seeds, jitters per seed, and per run
        its scenario (calibrated), model hash and per-member figures (seed × jitter).
    """
    out = {"format": FORMAT, "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "alpha": ALPHA, "versions": versions(), "seeds": [int(s) for s in seeds],
           "jitters": JITTERS, "jitter": JITTER, "runs": []}
    for name, label, kind, scn in runs:
        if progress:
            progress(f"{name} {label}")
        figs = ensemble(scn, kind, seeds, range(JITTERS))
        out["runs"].append({
            "scenario": name, "label": label, "kind": kind, "model_sha256": model_hash(
                scn["testbed"]), "scn": scn,
            "stable": figs.pop("stable").tolist(),
            "metrics": {key: _round(val) for key, val in figs.items()}})
    return out


# --- statistics: small pure functions -------------------------------------------------------

def paired_test(d: np.ndarray, margin: float) -> tuple[float, float, float]:
    """Two-sided paired t-test of the minimum-effect null |mean(d)| <= ``margin``.

    p = 2 P(T_{N-1} >= (|mean| - margin) / se), capped at 1: a mean inside the margin is never
    a change; equal differences outside it (a clipped voltage) have p = 0.

    Returns
    -------
    (mean, sd, p)

    Examples
    --------
    >>> m, sd, p = paired_test(np.array([1.0, 1.2, 0.9, 1.1]), 0.001)
    >>> round(m, 3), p < 0.01
    (1.05, True)
    >>> paired_test(np.full(5, 1e-4), 0.001)[2]
    1.0
    """
    d = np.asarray(d, dtype=float)
    mean, sd = float(d.mean()), float(d.std(ddof=1))
    excess = abs(mean) - margin
    if excess <= 0:
        return mean, sd, 1.0
    if sd == 0:
        return mean, sd, 0.0
    t = excess / (sd / np.sqrt(len(d)))
    return mean, sd, float(min(1.0, 2 * stats.t.sf(t, len(d) - 1)))


def holm(pvalues: Sequence[float], alpha: float = ALPHA) -> tuple[np.ndarray, np.ndarray]:
    """Holm's step-down: (rejected, adjusted p) for each p-value, family-wise level ``alpha``.

    Examples
    --------
    >>> rej, adj = holm([0.001, 0.04, 0.003], 0.01)
    >>> rej.tolist(), [round(float(a), 3) for a in adj]
    ([True, False, True], [0.003, 0.04, 0.006])
    """
    p = np.asarray(pvalues, dtype=float)
    m = len(p)
    order = np.argsort(p, kind="stable")
    adj_sorted = np.minimum(1.0, np.maximum.accumulate((m - np.arange(m)) * p[order]))
    adjusted = np.empty(m)
    adjusted[order] = adj_sorted
    return adjusted <= alpha, adjusted


def mde(sd_within: float, n: int, m: int, margin: float = 0.0, jitters: int = JITTERS,
        alpha: float = ALPHA, power: float = POWER) -> float:
    """Smallest shift of a figure's mean that the test finds with probability ``power``.

    ``sd_within``: spread of one figure between jitters of one seed; the paired difference
    against the mean of ``jitters`` baseline runs has sd ``sd_within · sqrt(1 + 1/jitters)``;
    the first Holm threshold α/m is used (the strictest a single change meets); ``margin``
    is the minimum-effect margin of :func:`paired_test`.

    Examples
    --------
    >>> round(mde(1.0, 8, 1, jitters=4, alpha=0.01), 2)
    1.74
    """
    df = n - 1
    crit = stats.t.ppf(1 - alpha / (2 * m), df) + stats.t.ppf(power, df)
    return float(margin + crit * sd_within * np.sqrt(1 + 1 / jitters) / np.sqrt(n))


def mean_ci(x: Sequence[float]) -> tuple[float, float]:
    """(mean, half-width of its 95 % t-interval) of ``x``."""
    x = np.asarray(x, dtype=float)
    return float(x.mean()), float(stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1)
                                  / np.sqrt(len(x)))


def margin(metric: str, base_mean: float) -> float:
    """Minimum-effect margin of a figure: :data:`MARGIN` of its mean, at least its resolution.

    Examples
    --------
    >>> margin("roll_iae", 0.5), margin("overshoot", 2.0)
    (0.0005, 0.5)
    """
    return max(MARGIN * abs(base_mean), RESOLUTION.get(metric, 0.0))


def sd_within(b: np.ndarray) -> float:
    """Spread of a figure between the jittered runs of one seed, pooled over seeds.

    ``b``: array (seeds, jitters).
    """
    return float(np.sqrt(np.mean(np.var(np.asarray(b, dtype=float), axis=1, ddof=1))))


@dataclass
class Row:
    """One figure of one run: the comparison and its verdict."""

    scenario: str
    label: str
    metric: str
    base: tuple          # (mean, 95 % half-width) over seeds of the per-seed baseline means
    now: tuple
    delta: float         # mean paired difference
    rel: float           # delta in % of |baseline mean| (NaN when that is 0)
    dz: float            # delta / sd of the differences (inf when they are all equal)
    sd_within: float
    p: float
    mde_rel: float = field(default=float("nan"))   # minimum detectable effect, % of |mean|
    p_holm: float = field(default=float("nan"))
    changed: bool = False


def compare_run(base_run: dict, cand: dict, n: int) -> list[Row]:
    """Rows of one run: baseline figures (its first ``n`` seeds) against candidate ``cand``.

    ``cand`` is :func:`ensemble` output with one jitter. Figures that are NaN in any member
    are left out.
    """
    rows = []
    for name in METRICS:
        b = np.array(base_run["metrics"][name], dtype=float)[:n]
        c = cand[name][:n, 0]
        if not (np.all(np.isfinite(b)) and np.all(np.isfinite(c))):
            continue
        per_seed = b.mean(axis=1)
        base_mean = float(per_seed.mean())
        delta, sd, p = paired_test(c - per_seed, margin(name, base_mean))
        rel = 100 * delta / abs(base_mean) if base_mean != 0 else float("nan")
        dz = delta / sd if sd > 0 else (0.0 if delta == 0 else float("inf") * np.sign(delta))
        rows.append(Row(base_run["scenario"], base_run["label"], name, mean_ci(per_seed),
                        mean_ci(c), delta, rel, dz, sd_within(b), p))
    return rows


def decide(rows: list[Row], n: int, jitters: int = JITTERS,
           alpha: float = ALPHA) -> list[Row]:
    """Holm over all ``rows`` (one regress run's family) and each row's detectable effect."""
    if not rows:
        return rows
    rejected, adjusted = holm([r.p for r in rows], alpha)
    for row, rej, adj in zip(rows, rejected, adjusted):
        row.changed, row.p_holm = bool(rej), float(adj)
        scale = abs(row.base[0])
        row.mde_rel = (100 * mde(row.sd_within, n, len(rows), margin(row.metric, scale),
                                 jitters, alpha) / scale if scale > 0 else float("nan"))
    return rows
