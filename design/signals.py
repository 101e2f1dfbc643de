"""The signals of Lemma 2 computed from a simulated run, by their definitions.

For the trajectory check of docs/theory.md §9.1: from the log of :func:`etpc.simulate.closed_loop`
(plant state ``x``, ESO state ``z_hat``, controller outputs ``u_tilde``/``u``, applied inputs
``u_applied``, outputs ``y``, sensor transmissions ``sc_sent``, measured delay ``d_sc``) this
module builds ξ_k = [z_k; u_{k−1}; ē_k] and w̄_k = (w_d, η, ρ̃, ν) from (6), (52), (58), (59)
and (67), with no use of M_S itself, so that M_S can be driven by them and compared.
"""

from __future__ import annotations

import numpy as np

from .interconnection import CHANNELS

__all__ = ["lemma2_signals", "replay"]


def _lagged(u, lag):
    """u_{k−lag} for every k (zero before the start)."""
    out = np.zeros_like(u)
    if lag < len(u):
        out[lag:] = u[:len(u) - lag] if lag else u
    return out


def lemma2_signals(model, log, chi):
    """ξ, w̄, w, d, ȳ and y_s of a run, from their definitions.

    Parameters
    ----------
    model : InterconnectedModel
        Gives the bounds, σ's, Γ₁, μ and the active channels (not its blocks).
    log : dict
        ``SimResult.log`` of a run with zero reference and ω_u = 0 (Appendix B).
    chi : ndarray (N, r)
        Exosystem state χ_k of the run (ω_k = C_w χ_k).

    Returns
    -------
    dict
        ``xi`` (N, nξ), ``wbar`` (N, active w̄), ``w`` (N, q), ``d`` (N,) the delay the ESO used
        (−1 before the first SC packet), ``ybar`` and ``ys``, and ``start``: the first sample
        whose ESO update used a packet.
    """
    s = model.structure
    plant, art = s.plant, s.art
    u, ut, ubar = log["u"], log["u_tilde"], log["u_applied"]
    N = len(u)
    u_prev = _lagged(u, 1)
    phi_sum = sum(_lagged(u, lag) @ art.phi[lag - 1].T for lag in range(1, art.h2 + 1)) \
        if art.h2 else np.zeros((N, plant.n))
    z = log["x"] + phi_sum
    e = np.hstack([z, chi]) - log["z_hat"]
    xi = np.hstack([z, u_prev, e])
    h1c, h2c = s.ca_bounds
    tau_ca = h2c - h1c
    w_d = (2.0 / tau_ca) * (ubar - 0.5 * (_lagged(u, h1c) + _lagged(u, h2c))) if tau_ca \
        else np.zeros_like(u)
    eta = (u - ut) / np.sqrt(model.sigma_u) if model.sigma_u > 0 else np.zeros_like(u)
    # ỹ_j: the sensor's held value (18) after its decision at j.
    sent_at = np.maximum.accumulate(np.where(log["sc_sent"], np.arange(N), -1))
    y_held = np.where((sent_at >= 0)[:, None], log["y"][np.maximum(sent_at, 0)], 0.0)
    rho = (log["y"] - y_held) / np.sqrt(model.sigma_y) if model.sigma_y > 0 \
        else np.zeros_like(log["y"])
    d = np.where(log["d_sc"] >= 0, np.minimum(log["d_sc"], s.sc_bounds[1]), -1)
    rho_t = np.zeros_like(rho)
    ok = d >= 0
    rho_t[ok] = rho[np.arange(N)[ok] - d[ok]] / (s.tau_sc + 1)
    Pi = u_prev @ art.Gamma1.T - phi_sum
    nu = Pi / s.mu if s.mu > 0 else np.zeros_like(Pi)
    parts = dict(zip(CHANNELS, (w_d, eta, rho_t, nu)))
    wbar = np.hstack([parts[c] for c in model.channels])
    u_d = u - u_prev
    ypart = dict(zip(CHANNELS, (u_d, ut, log["y"], u_d)))
    ybar = np.hstack([ypart[c] for c in model.channels])
    start = int(np.argmax(ok)) if ok.any() else N
    return {"xi": xi, "wbar": wbar, "w": log["w"], "d": d, "ybar": ybar, "ys": log["y_s"],
            "start": start, "Pi": Pi, "u_d": u_d}


def replay(model, sig):
    """Drive M_S from ξ at ``sig['start']`` with the logged w̄, w and d.

    Returns
    -------
    dict
        ``xi`` (M_S state for k >= start; earlier rows copied from ``sig``), ``ybar``, ``ys``.
    """
    xi = sig["xi"].copy()
    ybar = np.zeros_like(sig["ybar"])
    ys = np.zeros_like(sig["ys"])
    for k in range(sig["start"], len(xi)):
        ybar[k], ys[k] = model.outputs(xi[k], sig["wbar"][k], sig["w"][k])
        if k + 1 < len(xi):
            xi[k + 1] = model.step(int(sig["d"][k]), xi[k], sig["wbar"][k], sig["w"][k])
    return {"xi": xi, "ybar": ybar, "ys": ys}
