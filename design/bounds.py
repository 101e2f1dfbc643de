"""Exact lower bounds on Theorem 1's γ: H∞ norms of two LTI members of M_S's uncertainty set.

Theorem 1 bounds ‖y_s‖ ≤ γ ‖w‖ for every w̄ its multipliers admit; at a constant SC delay d,
every choice of w̄ below is admissible and gives an LTI system whose exact H∞ norm
(:func:`design.hinf.hinf_norm`) γ can therefore not undercut (docs/theory.md §9):

* ``closed_loop``: w̄ = (0, 0, 0, Π/μ), the loop closed with the true Π of (67) (an FIR of u_d,
  carried in a u_d history). With σ = 0 and a constant CA delay (τ_CA = 0) this *is* the real
  closed loop w → y_s at SC delay d, the quantity γ is meant to bound: 0.2102 for (34).
* ``delta_zero``: w̄ = 0, M_S's F̄ channel with every uncertainty removed (ν ≡ 0, which drops
  Π from y and y_s): not a physical loop, but admissible (0.2244 for (34)).

Each is the maximum over the SC delays d ∈ [h_1^SC, h_2^SC].
"""

from __future__ import annotations

import numpy as np

from .hinf import hinf_norm

__all__ = ["closed_loop_system", "gamma_lower_bounds"]


def closed_loop_system(model, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of w → y_s for the i-th SC delay with ν = Π/μ and the other w̄ zero.

    State [ξ; u_{d,k−1}; …; u_{d,k−F}] with F = len(Π taps); u_{d,k} is M_S's u_d output
    (the ν channel's ȳ rows, :class:`design.interconnection.ChannelLayout`) with w̄ = 0, and
    μ ν_k = Π_k = Σ_f taps[f−1] u_{d,k−f} enters ξ⁺ through Ḡ's ν columns and y_s through D̄_s.
    """
    b, s = model.blocks, model.structure
    A = b["A"][i]
    if "nu" not in model.channels:
        return A, b["F"], b["Cs"]
    lay = model.layout
    cols, rows = lay.wbar_slice("nu"), lay.ybar_slice("nu")
    m = rows.stop - rows.start
    taps = s.taps
    F = len(taps)
    nx = A.shape[0]
    Hud, Jud = b["H"][rows], b["J"][rows]
    # ν = Π / μ: Ḡ_ν ν = (Ḡ_ν / μ) Σ_f taps[f−1] u_{d,k−f}.
    Pi = np.hstack(list(taps)) / s.mu
    Aa = np.zeros((nx + F * m, nx + F * m))
    Aa[:nx, :nx] = A
    Aa[:nx, nx:] = b["G"][i][:, cols] @ Pi
    Aa[nx:nx + m, :nx] = Hud
    Aa[nx + m:, nx:nx + (F - 1) * m] = np.eye((F - 1) * m)
    Ba = np.vstack([b["F"], Jud, np.zeros(((F - 1) * m, Jud.shape[1]))])
    Ca = np.hstack([b["Cs"], b["Ds"][:, cols] @ Pi])
    return Aa, Ba, Ca


def gamma_lower_bounds(model) -> dict[str, float]:
    """``{"closed_loop": ..., "delta_zero": ...}``: the two exact lower bounds on γ.

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> from etpc.runner import plant_from, gains_from
    >>> from etpc.design.interconnection import interconnected_model
    >>> scn = load_scenario("example1")
    >>> ms = interconnected_model(plant_from(scn), gains_from(scn), (2, 2), (2, 2), 3e-4, 3e-5)
    >>> {k: round(v, 4) for k, v in gamma_lower_bounds(ms).items()}
    {'closed_loop': 0.2102, 'delta_zero': 0.2244}
    """
    b = model.blocks
    n_d = len(b["A"])
    closed = max(hinf_norm(*closed_loop_system(model, i)) for i in range(n_d))
    zero = max(hinf_norm(b["A"][i], b["F"], b["Cs"]) for i in range(n_d))
    return {"closed_loop": float(closed), "delta_zero": float(zero)}
