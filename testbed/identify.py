"""Least-squares identification of the test-bed's roll model from an open-loop experiment.

The experiment drives the roll command with a multisine of cosines (so the open-loop double
integrator stays near level: every component integrates to a bounded swing) and reads the
encoder. The model fitted is the continuous one behind (39), with the terms the MJCF may add:

    θ̈ = K_s (u − τ u̇) − c θ̇ − κ θ + a,

where τ absorbs the motor lag (first order at low frequency), c the damping, κ a pendulum
stiffness (centre of mass below the pivot) and a a constant torque. Integrating twice from
the start turns it into a regression linear in the parameters,

    θ(t) = θ_0 + β t + (a/2) t² + K_s I²[u] − K_s τ I[u] − c I[θ] − κ I²[θ],

(I: running integral from 0, β = θ̇_0 + c θ_0), solved by least squares on the measured angle
(integrating the encoder signal averages its quantization out). The discrete (A, B) is the
exact ZOH discretization of (θ, θ̇)' = [[0, 1], [−κ, −c]] (θ, θ̇) + [0, K_s]' u at T_s, to be
compared with (36).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

__all__ = ["multisine", "fit_roll_model", "zoh", "identify"]


def multisine(t, amplitude=3.0, freqs=(0.2, 0.3, 0.45, 0.6, 0.8)):
    """Sum of cosines, ``amplitude`` V in total, at ``freqs`` Hz.

    Examples
    --------
    >>> multisine(np.array([0.0]))
    array([3.])
    """
    t = np.asarray(t, dtype=float)
    return amplitude / len(freqs) * np.sum([np.cos(2 * np.pi * f * t) for f in freqs], axis=0)


def _integral(x, Ts, zoh_input=False):
    """Running integral from 0 of samples ``x``: rectangles for a ZOH input, else trapezoids."""
    if zoh_input:
        return np.concatenate([[0.0], np.cumsum(x[:-1]) * Ts])
    return np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1])) * Ts])


def _double_integral_zoh(u, Ts):
    """∫∫u exactly for a piecewise-constant u (held over each sample)."""
    v = _integral(u, Ts, zoh_input=True)
    return np.concatenate([[0.0], np.cumsum(v[:-1] * Ts + 0.5 * u[:-1] * Ts ** 2)])


def fit_roll_model(y, u, Ts):
    """Fit the model of the module docstring to encoder samples ``y`` under inputs ``u``.

    Parameters
    ----------
    y : ndarray (N,)
        Measured roll at t_k = k T_s, rad.
    u : ndarray (N,)
        Roll command held over [t_k, t_{k+1}), V.
    Ts : float

    Returns
    -------
    dict
        ``ks``, ``tau``, ``c``, ``kappa``, ``a`` and ``fit`` (100 (1 − ‖y − ŷ‖/‖y − ȳ‖), %).

    Examples
    --------
    >>> Ts = 0.01; t = np.arange(2000) * Ts; u = multisine(t)
    >>> y = 0.1 * _double_integral_zoh(u, Ts)          # θ̈ = 0.1 u exactly
    >>> round(fit_roll_model(y, u, Ts)["ks"], 4)
    0.1
    """
    y, u = np.asarray(y, float), np.asarray(u, float)
    t = np.arange(len(y)) * Ts
    Phi = np.column_stack([np.ones_like(t), t, t ** 2, _double_integral_zoh(u, Ts),
                           _integral(u, Ts, zoh_input=True), _integral(y, Ts),
                           _integral(_integral(y, Ts), Ts)])
    theta, *_ = np.linalg.lstsq(Phi, y, rcond=None)
    _, _, half_a, ks, ks_tau, minus_c, minus_kappa = theta
    residual = y - Phi @ theta
    fit = 100 * (1 - np.linalg.norm(residual) / np.linalg.norm(y - y.mean()))
    return {"ks": float(ks), "tau": float(-ks_tau / ks), "c": float(-minus_c),
            "kappa": float(-minus_kappa), "a": float(2 * half_a), "fit": float(fit)}


def zoh(ks, c, kappa, Ts):
    """Exact ZOH discretization (A, B) of θ̈ = K_s u − c θ̇ − κ θ at ``Ts``.

    Examples
    --------
    >>> A, B = zoh(0.1, 0.0, 0.0, 0.01)
    >>> A.round(6).tolist(), B.round(7).tolist()
    ([[1.0, 0.01], [0.0, 1.0]], [[5e-06], [0.001]])
    """
    M = np.zeros((3, 3))
    M[:2, :2] = [[0.0, 1.0], [-kappa, -c]]
    M[1, 2] = ks
    E = expm(M * Ts)
    return E[:2, :2], E[:2, 2:]


def identify(scn, duration=20.0, amplitude=3.0):
    """Run the open-loop experiment on the scenario's test-bed and fit the roll model.

    Parameters
    ----------
    scn : dict
        Validated scenario (its ``[testbed]`` section and ``plant.Ts`` are used).
    duration : float
        Experiment length, s.
    amplitude : float
        Multisine amplitude, V.

    Returns
    -------
    dict
        ``ks``, ``A``, ``B``, ``fit`` (the JSON of ``etpc testbed identify``), and ``tau``,
        ``c``, ``kappa``, ``a``, ``mixer_scale``, ``model_ks`` (K_s the mixer aims at, from
        the compiled model) and ``stop_reason`` (None unless roll left its range).
    """
    from .experiments import make_plant
    Ts = scn["plant"]["Ts"]
    plant = make_plant(scn)
    steps = int(round(duration / Ts))
    u = multisine(np.arange(steps) * Ts, amplitude)
    y = np.zeros(steps)
    zero = np.zeros(1)
    stop_reason = None
    for k in range(steps):
        y[k] = plant.output()[0][0]
        plant.advance(u[k:k + 1], zero)
        stop_reason = plant.check(scn["run"]["divergence_bound"])
        if stop_reason is not None:
            steps = k + 1
            break
    est = fit_roll_model(y[:steps], u[:steps], Ts)
    A, B = zoh(est["ks"], est["c"], est["kappa"], Ts)
    return {"ks": est["ks"], "A": A.tolist(), "B": B.tolist(), "fit": est["fit"],
            "tau": est["tau"], "c": est["c"], "kappa": est["kappa"], "a": est["a"],
            "mixer_scale": plant.mixer.scale, "model_ks": plant.ks, "stop_reason": stop_reason}
