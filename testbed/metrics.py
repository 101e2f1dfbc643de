"""Roll-tracking figures of a run: per set-point change, after the load disturbance, overall.

:func:`tracking_metrics` gives settling time and overshoot after each set-point change, IAE,
the steady-state error after the disturbance and the transmission rates (``etpc testbed``
writes them to ``summary.json``). :func:`run_metrics` flattens one run into the scalar figures
the regression ensembles compare (:data:`METRICS`), adding the load recovery time, the motor
voltages and the pitch/yaw excursions from the hover's telemetry
(:meth:`testbed.plant.HoverPlant.attach_telemetry`).

A step's segment runs from its set-point change to the next change of the set-point or of the
disturbance (whichever comes first), so the disturbance does not count against a step.
"""

from __future__ import annotations

import numpy as np

__all__ = ["change_indices", "step_response", "rise_time", "tracking_metrics",
           "METRICS", "run_metrics"]


def change_indices(signal):
    """Indices i > 0 where the rows of ``signal`` (N, dim) differ from row i − 1."""
    signal = np.asarray(signal)
    if len(signal) < 2:
        return np.zeros(0, dtype=int)
    diff = np.any(signal[1:] != signal[:-1], axis=tuple(range(1, signal.ndim)))
    return np.flatnonzero(diff) + 1


def step_response(t, y, start_value, target, band=0.05):
    """Overshoot (% of the step) and settling time of one segment of a step response.

    Parameters
    ----------
    t, y : ndarray (N,)
        Time from the set-point change and output over the segment.
    start_value, target : float
        Output before the change and the new set-point.
    band : float
        Settled when |y − target| stays within ``band`` × |step| to the end of the segment.

    Returns
    -------
    overshoot : float
        Largest excursion past ``target`` in the step's direction, % of |step| (>= 0).
    settling_time : float or None
        None when the segment ends outside the band.

    Examples
    --------
    >>> t = np.arange(0, 5, 0.01)
    >>> y = 1 - np.exp(-2 * t)
    >>> ov, ts = step_response(t, y, 0.0, 1.0)
    >>> ov, round(ts, 2)
    (0.0, 1.5)
    """
    step = target - start_value
    if step == 0 or len(y) == 0:
        return 0.0, None
    overshoot = max(0.0, float(np.max((y - target) * np.sign(step))) / abs(step) * 100)
    outside = np.flatnonzero(np.abs(y - target) > band * abs(step))
    if len(outside) == 0:
        return overshoot, 0.0
    last = outside[-1]
    return overshoot, (None if last == len(y) - 1 else float(t[last + 1]))


def rise_time(t: np.ndarray, y: np.ndarray, start_value: float, target: float,
              low: float = 0.1, high: float = 0.9) -> float | None:
    """Time from ``low`` to ``high`` of the step, crossings interpolated between samples.

    None when the output never reaches ``high``; linear interpolation keeps the figure
    continuous in the physics (a sample count would move in steps of T_s).

    Examples
    --------
    >>> t = np.arange(0, 5, 0.01)
    >>> round(rise_time(t, 1 - np.exp(-2 * t), 0.0, 1.0), 3)
    1.099
    """
    step = target - start_value
    if step == 0 or len(y) < 2:
        return None
    frac = (np.asarray(y) - start_value) / step
    times = []
    for level in (low, high):
        above = np.flatnonzero(frac >= level)
        if len(above) == 0:
            return None
        j = above[0]
        if j == 0:
            times.append(float(t[0]))
            continue
        f0, f1 = frac[j - 1], frac[j]
        times.append(float(t[j - 1] + (level - f0) / (f1 - f0) * (t[j] - t[j - 1])))
    return times[1] - times[0]


def tracking_metrics(result, Ts, band=0.05, window=3.0):
    """Figures of one :class:`etpc.simulate.SimResult` on a SISO loop.

    Parameters
    ----------
    result : SimResult
    Ts : float
    band : float
        Settling band, fraction of each step.
    window : float
        The disturbance's steady-state error is the mean |y_s − r| over the last ``window`` s
        of its segment (before the next set-point change or the end of the run).

    Returns
    -------
    dict
        ``steps`` (list of {t, target, overshoot, settling_time}), ``disturbance`` (list of
        {t, peak_error, steady_state_error}), ``iae``, ``sc_rate``, ``ca_rate``, ``stable``.
    """
    log = result.log
    t, r, y, w = log["t"], log["r"][:, 0], log["y_s"][:, 0], log["w"]
    n = len(t)
    r_changes = [0] + list(change_indices(r[:, None]))
    w_changes = list(change_indices(w))
    boundaries = sorted(set(r_changes + w_changes + [n]))
    steps = []
    for i in r_changes:
        if i >= n:
            continue
        end = next(b for b in boundaries if b > i)
        before = y[i - 1] if i > 0 else y[0]
        ov, ts = step_response(t[i:end] - t[i], y[i:end], before, r[i], band)
        steps.append({"t": float(t[i]), "target": float(r[i]), "overshoot": ov,
                      "settling_time": ts})
    disturbance = []
    tail = max(1, int(round(window / Ts)))
    for i in w_changes:
        end = next((b for b in sorted(r_changes[1:] + [n]) if b > i), n)
        err = np.abs(y[i:end] - r[i:end])
        disturbance.append({"t": float(t[i]), "peak_error": float(err.max()),
                            "steady_state_error": float(err[-tail:].mean())})
    s = result.summary
    return {"steps": steps, "disturbance": disturbance, "iae": s["iae"],
            "sc_rate": s["sc_rate"], "ca_rate": s["ca_rate"], "stable": s["stable"]}


# name: (unit, meaning) of every figure of run_metrics, in table order
METRICS = {
    "roll_iae": ("rad s", "IAE of roll over the run"),
    "rise_time": ("s", "mean 10-90 % rise time of the set-point changes"),
    "overshoot": ("%", "largest overshoot of any set-point change"),
    "settling_time": ("s", "longest 5 % settling time (censored at the segment's end)"),
    "load_peak": ("rad", "peak |roll error| after the load step"),
    "load_recovery": ("s", "time after the load until |error| stays within 10 % of its peak"),
    "steady_state_error": ("rad", "mean |roll error| over the last second before the next change"),
    "sc_rate": ("", "sensor packets per sample"),
    "ca_rate": ("", "control packets per sample"),
    "v_peak": ("V", "largest |motor voltage| (after dead zone and saturation)"),
    "v_rms": ("V", "RMS motor voltage"),
    "pitch_excursion": ("rad", "RMS of pitch minus its set-point"),
    "yaw_excursion": ("rad", "RMS of yaw minus its set-point"),
}


def _held(steps, t):
    """A piecewise-constant set-point [[t, deg], ...] at times ``t``, rad: what the hold loop
    of :mod:`testbed.loop` tracks."""
    from .loop import setpoint, setpoint_arrays
    times, values = setpoint_arrays(steps)
    return np.array([setpoint(times, values, float(ti)) for ti in t])


def run_metrics(result, scn: dict, recovery_band: float = 0.1,
                window: float = 1.0) -> dict:
    """The scalar regression figures (:data:`METRICS`) of one test-bed run.

    Parameters
    ----------
    result : SimResult
        A run of :func:`testbed.experiments.simulate_testbed` (its log has the telemetry).
    scn : dict
        The run's scenario (``plant.Ts``, the pitch/yaw set-points).
    recovery_band : float
        Load recovery: |error| within this fraction of its peak to the end of the segment.
    window : float
        Steady-state error: mean |error| over the last ``window`` s of the load's segment.

    Returns
    -------
    dict
        ``{name: float}`` in :data:`METRICS` order (NaN when the run has no set-point change
        or no load step), plus ``stable`` (bool).
    """
    Ts = scn["plant"]["Ts"]
    tm = tracking_metrics(result, Ts, window=window)
    log = result.log
    t, n = log["t"], len(log["t"])
    err = np.abs(log["y_s"][:, 0] - log["r"][:, 0])
    nan = float("nan")
    out = dict.fromkeys(METRICS, nan)
    out.update(roll_iae=tm["iae"], sc_rate=tm["sc_rate"], ca_rate=tm["ca_rate"])
    if tm["steps"]:
        y, r = log["y_s"][:, 0], log["r"][:, 0]
        starts = [int(round(s["t"] / Ts)) for s in tm["steps"]]
        bounds = sorted(set(starts + [int(j) for j in change_indices(log["w"])] + [n]))
        rises = []
        for i in starts:
            end = next(b for b in bounds if b > i)
            rise = rise_time(t[i:end] - t[i], y[i:end], y[i - 1] if i else y[0], r[i])
            rises.append((end - i) * Ts if rise is None else rise)
        out["rise_time"] = float(np.mean(rises))
        ends = [s["t"] for s in tm["steps"][1:]] + [n * Ts]
        out["overshoot"] = float(max(s["overshoot"] for s in tm["steps"]))
        out["settling_time"] = max(end - s["t"] if s["settling_time"] is None
                                   else s["settling_time"] for s, end in zip(tm["steps"], ends))
    w_changes = change_indices(log["w"])
    if len(w_changes):
        i = int(w_changes[0])
        r_changes = [int(j) for j in change_indices(log["r"][:, :1]) if j > i]
        seg = err[i:(r_changes[0] if r_changes else n)]
        outside = np.flatnonzero(seg > recovery_band * seg.max())
        out["load_peak"] = float(seg.max())
        out["load_recovery"] = float(len(seg) if outside[-1] == len(seg) - 1
                                     else outside[-1] + 1) * Ts
        out["steady_state_error"] = tm["disturbance"][0]["steady_state_error"]
    motors, joints = log["motors"], log["joints"]
    if len(motors):
        out["v_peak"] = float(np.abs(motors).max())
        out["v_rms"] = float(np.sqrt(np.mean(motors ** 2)))
        tb = scn["testbed"]
        for col, axis in ((1, "pitch"), (0, "yaw")):
            dev = joints[:, col] - _held(tb[f"{axis}_steps"], t)
            locked = tb[f"{axis}_mode"] == "locked"
            out[f"{axis}_excursion"] = 0.0 if locked else float(np.sqrt(np.mean(dev ** 2)))
    out["stable"] = bool(tm["stable"])
    return out
