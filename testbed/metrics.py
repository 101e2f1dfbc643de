"""Roll-tracking figures of a run: per set-point change, after the load disturbance, overall.

These are the quantities the regression tests hold to golden values
(``tests/golden_testbed.json``): settling time and overshoot after each set-point change,
IAE, the steady-state error after the disturbance, and the transmission rates.

A step's segment runs from its set-point change to the next change of the set-point or of the
disturbance (whichever comes first), so the disturbance does not count against a step.
"""

from __future__ import annotations

import numpy as np

__all__ = ["change_indices", "step_response", "tracking_metrics"]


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
