"""Lemma 2: the delay-free model M_S of (22)-(24), with the corrections of docs/theory.md.

The closed loop (1), (8)-(19) is written, exactly, as

    ξ_{k+1} = Ā_d ξ_k + Ḡ_d w̄_k + F̄ w_k,     ȳ_k = H̄ ξ_k + D̄ w̄_k + J̄ w_k,
    y_{s,k} = C̄_s ξ_k + D̄_s w̄_k                                                     (22), (72)

with ξ = [z; u_{k−1}; ē] (z the Artstein state (12), ē = z̄ − ẑ̄ the ESO error on z̄ = [z; χ]),
d = d_k^SC the delay the ESO uses, w̄ = (w_d, η, ρ̃, ν) ∈ R^{m+m+p+n} and
ȳ = (u_d, ũ, y, u_d) ∈ R^{m+m+p+m}. Each w̄ entry is bounded by the matching ȳ entry
(Lemma 1, (60)-(64)), which is what Theorem 1 uses. Every block (docs/theory.md §1-4b):

* z row: z_{k+1} = A z + B̃ u + G w_d + F w (docs/theory.md §3, G = (τ_CA/2) B) with
  u = ũ + √σ_u η and ũ = 𝒦 ẑ̄ = K_z z − 𝒦 ē + K_w w, 𝒦 = [K_z, K_w C_w] (docs/theory.md §1), which
  holds when w = ω = C_w χ (Appendix B: ω_u = 0). Hence [A + B̃K_z, 0, −B̃𝒦], Ḡ row
  [G, √σ_u B̃, 0, 0], F̄ row F + B̃K_w.
* u row (the u_{k−1} of ξ_{k+1}): u_k = K_z z − 𝒦 ē + K_w w + √σ_u η, so [K_z, 0, −𝒦],
  Ḡ row [0, √σ_u I, 0, 0] (docs/theory.md §4b; printed as zeros), F̄ row K_w.
* ē row: z̄_{k+1} = 𝒜 z̄ + ℬ̃ u + 𝒢 w_d with 𝒢 = [G; 0], and by (51) the ESO innovation
  (16) is e_k = 𝒞𝒜^{−d} ē_k − √σ_y ρ_{k−d}, ρ_j = (y_j − ỹ_j)/√σ_y (52) the sensor's
  hold error. So ē_{k+1} = (𝒜 − 𝒜^d ℒ 𝒞 𝒜^{−d}) ē + 𝒢 w_d + (τ_SC + 1)√σ_y 𝒜^d ℒ ρ̃ with
  ρ̃_k = ρ_{k−d}/(τ_SC + 1) as in (59); the paper prints −τ_SC (docs/theory.md §2) and a minus sign:
  the sign is the one the trajectory test demands and is immaterial to Theorem 1 (Δ_ρ is any
  operator of norm ≤ 1; flipping it is a congruence that keeps every multiplier).
* outputs: u_d = u_k − u_{k−1} = [K_z, −I, −𝒦] ξ + √σ_u η + K_w w; ũ = [K_z, 0, −𝒦] ξ + K_w w;
  y = C x = C z − C(Φ_k(h_1) + Φ_k(h_2)) = [C, −CΓ₁, 0] ξ + μ C ν with Φ sum = Γ₁ u_{k−1} − Π_k
  (66)-(67), ν = Π/μ (docs/theory.md §4; the paper prints +CΓ₁); y_s likewise with C_s.
* μ is the H∞ norm of the FIR u_d ↦ Π of (67), computed by :func:`design.hinf.fir_hinf_norm`.

A channel that is identically zero is dropped from w̄ and ȳ (its multiplier would only add
conservatism): w_d when τ_CA = 0, η when σ_u = 0, ρ̃ when σ_y = 0, ν when μ = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from etpc import checks
from etpc.artstein import artstein, inverse_powers
from etpc.model import ModelError
from etpc.steady_state import k_w_steady_state

from .hinf import fir_hinf_norm

__all__ = ["DesignError", "CHANNELS", "ChannelLayout", "channel_layout", "PRINTED_VARIANTS",
           "Lemma2Structure", "lemma2_structure",
           "InterconnectedModel", "interconnected_model", "ms_blocks", "pi_taps", "active_channels",
           "restrict"]

CHANNELS = ("w_d", "eta", "rho", "nu")
#: Printed forms of (24) docs/theory.md corrects; selectable to find which one gives the paper's γ.
PRINTED_VARIANTS = ("gamma1_sign", "rho_tau", "u_row_zero")


class DesignError(ValueError):
    """Bad input to the design tools, with the name of the offending field."""


def pi_taps(A, B, h1, h2):
    """Taps of the FIR Π_k = Σ_f taps[f−1] u_{d,k−f} of (67) (docs/theory.md §4).

    ``taps[f-1] = ½ Σ_{i=1,2} Σ_{j: j+f <= h_i−1} A^{−j−1} B``, f = 1 .. h_2 − 1.
    """
    Ainv = inverse_powers(A, h2 + 1)
    taps = np.zeros((max(h2 - 1, 0), A.shape[0], B.shape[1]))
    for h in (h1, h2):
        for j in range(h):
            for f in range(1, h - j):
                taps[f - 1] += 0.5 * Ainv[j + 1] @ B
    return taps


@dataclass(frozen=True, eq=False)
class Lemma2Structure:
    """The gain-independent part of M_S: plant, bounds, Artstein matrices, 𝒜^{±d}, Π and μ.

    Built once per (plant, bounds) by :func:`lemma2_structure`; :func:`ms_blocks` then costs a
    few products per gain set, which is what the CCL iterations need.
    """

    plant: object
    sc_bounds: tuple
    ca_bounds: tuple
    art: object
    Aa_pow: np.ndarray       # 𝒜^d, d = 0..h2_SC
    CAa_inv: np.ndarray      # 𝒞 𝒜^{−d}
    taps: np.ndarray         # Π taps
    mu: float

    @property
    def delays(self):
        """SC delays d = h_1^SC .. h_2^SC, one LMI each in Theorem 1."""
        return tuple(range(self.sc_bounds[0], self.sc_bounds[1] + 1))

    @property
    def tau_sc(self):
        return self.sc_bounds[1] - self.sc_bounds[0]

    @property
    def tau_ca(self):
        return self.ca_bounds[1] - self.ca_bounds[0]

    def dims(self):
        """Sizes of ξ, w and y_s (w̄ and ȳ: :func:`channel_layout`)."""
        p = self.plant
        return {"xi": 2 * p.n + p.m + p.r, "w": p.q, "ys": p.ps}


def lemma2_structure(plant, sc_bounds, ca_bounds):
    """Build :class:`Lemma2Structure` (bounds checked, μ computed).

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> from etpc.runner import plant_from
    >>> s = lemma2_structure(plant_from(load_scenario("example1")), (2, 2), (2, 2))
    >>> s.delays, round(s.mu, 4)
    ((2,), 0.1393)
    """
    sc = checks.delay_bounds(sc_bounds, "network.sc.bounds", error=DesignError)
    ca = checks.delay_bounds(ca_bounds, "network.ca.bounds", error=DesignError)
    art = artstein(plant.A, plant.B, *ca)
    Aa = plant.A_aug
    pw = np.empty((sc[1] + 1,) + Aa.shape)
    pw[0] = np.eye(Aa.shape[0])
    for d in range(1, sc[1] + 1):
        pw[d] = Aa @ pw[d - 1]
    CAa_inv = np.einsum("pi,dij->dpj", plant.C_aug, inverse_powers(Aa, sc[1] + 1))
    taps = pi_taps(plant.A, plant.B, *ca)
    return Lemma2Structure(plant, sc, ca, art, pw, CAa_inv, taps, fir_hinf_norm(taps))


def active_channels(structure, sigma_u, sigma_y):
    """The w̄/ȳ channels that are not identically zero (module docstring)."""
    on = {"w_d": structure.tau_ca > 0, "eta": sigma_u > 0, "rho": sigma_y > 0,
          "nu": structure.mu > 0}
    return tuple(c for c in CHANNELS if on[c])


def ms_blocks(structure, K, L, Kw, sigma_u, sigma_y, variant=()):
    """Every block of M_S for one gain set, without checks (affine in K, ℒ, K_w).

    Returns
    -------
    dict
        ``A``, ``G``: arrays indexed by d − h_1^SC; ``F``, ``H``, ``D``, ``J``, ``Cs``, ``Ds``.
        w̄ columns and ȳ rows are in :data:`CHANNELS` order, all four channels present.
    """
    s, p = structure, structure.plant
    n, m, r, pp = p.n, p.m, p.r, p.p
    art = s.art
    K = np.asarray(K, dtype=float)
    L = np.asarray(L, dtype=float)
    Kw = np.asarray(Kw, dtype=float)
    Kz = art.k_z(K)
    Kaug = np.hstack([Kz, Kw @ p.Cw])
    Bt = art.B_tilde
    ne = n + r
    G = art.G
    Gcal = np.vstack([G, np.zeros((r, m))])
    g1 = art.Gamma1 if "gamma1_sign" not in variant else -art.Gamma1
    rho_gain = (s.tau_sc if "rho_tau" in variant else s.tau_sc + 1) * np.sqrt(sigma_y)
    su = np.sqrt(sigma_u)
    top = np.hstack([p.A + Bt @ Kz, np.zeros((n, m)), -Bt @ Kaug])
    mid = np.hstack([Kz, np.zeros((m, m)), -Kaug])
    A_list, G_list = [], []
    for d in structure.delays:
        AdL = s.Aa_pow[d] @ L
        bottom = np.hstack([np.zeros((ne, n + m)), p.A_aug - AdL @ s.CAa_inv[d]])
        A_list.append(np.vstack([top, mid, bottom]))
        u_row_eta = np.zeros((m, m)) if "u_row_zero" in variant else su * np.eye(m)
        G_list.append(np.block([
            [G, su * Bt, np.zeros((n, pp)), np.zeros((n, n))],
            [np.zeros((m, m)), u_row_eta, np.zeros((m, pp)), np.zeros((m, n))],
            [Gcal, np.zeros((ne, m)), rho_gain * AdL, np.zeros((ne, n))],
        ]))
    ud_row = np.hstack([Kz, -np.eye(m), -Kaug])
    H = np.vstack([ud_row, np.hstack([Kz, np.zeros((m, m)), -Kaug]),
                   np.hstack([p.C, -p.C @ g1, np.zeros((pp, ne))]), ud_row])
    mu = s.mu
    ud_d = np.hstack([np.zeros((m, m)), su * np.eye(m), np.zeros((m, pp + n))])
    D = np.vstack([ud_d, np.zeros((m, 2 * m + pp + n)),
                   np.hstack([np.zeros((pp, 2 * m + pp)), mu * p.C]), ud_d])
    J = np.vstack([Kw, Kw, np.zeros((pp, p.q)), Kw])
    F = np.vstack([p.F + Bt @ Kw, Kw, np.zeros((ne, p.q))])
    Cs = np.hstack([p.Cs, -p.Cs @ g1, np.zeros((p.ps, ne))])
    Ds = np.hstack([np.zeros((p.ps, 2 * m + pp)), mu * p.Cs])
    return {"A": np.array(A_list), "G": np.array(G_list), "F": F, "H": H, "D": D, "J": J,
            "Cs": Cs, "Ds": Ds}


@dataclass(frozen=True)
class ChannelLayout:
    """Where each active channel sits in w̄ and ȳ: the one definition of the stacking.

    The full vectors hold every channel of :data:`CHANNELS` in that order, with sizes
    w̄ = (w_d: m, η: m, ρ̃: p, ν: n) and ȳ = (u_d: m, ũ: m, y: p, u_d: m); the active vectors
    keep only ``channels``, in the same order.

    Examples
    --------
    >>> lay = ChannelLayout(("eta", "rho", "nu"), {"w_d": 1, "eta": 1, "rho": 1, "nu": 2},
    ...                     {"w_d": 1, "eta": 1, "rho": 1, "nu": 1})
    >>> lay.wbar_slice("nu"), lay.ybar_slice("nu"), lay.n_wbar, lay.n_ybar
    (slice(2, 4, None), slice(2, 3, None), 4, 3)
    """

    channels: tuple
    wbar_sizes: dict
    ybar_sizes: dict

    @staticmethod
    def _slices(sizes, names):
        out, start = {}, 0
        for c in names:
            out[c] = slice(start, start + sizes[c])
            start += sizes[c]
        return out

    def wbar_slice(self, name):
        """Columns of channel ``name`` in the active w̄."""
        return self._slices(self.wbar_sizes, self.channels)[name]

    def ybar_slice(self, name):
        """Rows of channel ``name`` in the active ȳ."""
        return self._slices(self.ybar_sizes, self.channels)[name]

    @property
    def n_wbar(self):
        return sum(self.wbar_sizes[c] for c in self.channels)

    @property
    def n_ybar(self):
        return sum(self.ybar_sizes[c] for c in self.channels)

    def _full_index(self, sizes):
        full = self._slices(sizes, CHANNELS)
        return np.concatenate([[]] + [np.arange(full[c].start, full[c].stop)
                                      for c in self.channels]).astype(int)

    def wbar_index(self):
        """Indices of the active w̄ entries in the full four-channel w̄."""
        return self._full_index(self.wbar_sizes)

    def ybar_index(self):
        """Indices of the active ȳ entries in the full four-channel ȳ."""
        return self._full_index(self.ybar_sizes)


def channel_layout(plant, channels: tuple = CHANNELS) -> ChannelLayout:
    """:class:`ChannelLayout` of ``plant`` for the active ``channels``."""
    bad = sorted(set(channels) - set(CHANNELS))
    if bad:
        raise DesignError(f"channels: unknown {bad[0]!r}; accepts {', '.join(CHANNELS)}")
    m, p, n = plant.m, plant.p, plant.n
    return ChannelLayout(tuple(c for c in CHANNELS if c in channels),
                         {"w_d": m, "eta": m, "rho": p, "nu": n},
                         {"w_d": m, "eta": m, "rho": p, "nu": m})


@dataclass(frozen=True, eq=False)
class InterconnectedModel:
    """M_S of Lemma 2 for one gain set, σ pair and delay bounds (module docstring).

    Attributes
    ----------
    structure : Lemma2Structure
    K, L, Kw : ndarray
        Gains; ``Kw`` is the one used (steady-state when none was given).
    sigma_u, sigma_y : float
    channels : tuple of str
        Active w̄/ȳ channels (subset of :data:`CHANNELS`).
    blocks : dict
        :func:`ms_blocks` output restricted to the active channels.
    """

    structure: Lemma2Structure
    K: np.ndarray
    L: np.ndarray
    Kw: np.ndarray
    sigma_u: float
    sigma_y: float
    channels: tuple
    blocks: dict

    @property
    def layout(self):
        """:class:`ChannelLayout` of the active channels."""
        return channel_layout(self.structure.plant, self.channels)

    def delay_index(self, d):
        h1, h2 = self.structure.sc_bounds
        if not h1 <= d <= h2:
            raise DesignError(f"d: SC delay {d} outside the bounds [{h1}, {h2}]")
        return d - h1

    def step(self, d, xi, wbar, w):
        """ξ_{k+1} of (22) for the SC delay d; ``wbar`` lists the active channels only."""
        i = self.delay_index(d)
        b = self.blocks
        return b["A"][i] @ xi + b["G"][i] @ wbar + b["F"] @ w

    def outputs(self, xi, wbar, w):
        """(ȳ_k, y_{s,k}) of (22), (72)."""
        b = self.blocks
        return b["H"] @ xi + b["D"] @ wbar + b["J"] @ w, b["Cs"] @ xi + b["Ds"] @ wbar


def restrict(blocks, structure, channels):
    """Keep the w̄ columns and ȳ rows of the active ``channels``."""
    lay = channel_layout(structure.plant, channels)
    wi, yi = lay.wbar_index(), lay.ybar_index()
    out = dict(blocks)
    out["G"] = blocks["G"][:, :, wi]
    out["H"] = blocks["H"][yi]
    out["D"] = blocks["D"][np.ix_(yi, wi)]
    out["J"] = blocks["J"][yi]
    out["Ds"] = blocks["Ds"][:, wi]
    return out


def interconnected_model(plant, gains, sc_bounds, ca_bounds, sigma_u, sigma_y, variant=(),
                         structure=None):
    """Build M_S of Lemma 2 after checking every input.

    Parameters
    ----------
    plant : etpc.model.Plant
    gains : etpc.model.Gains
        ``K`` and ``L`` must satisfy Assumption 5; ``Kw = None`` uses the steady-state K_w.
    sc_bounds, ca_bounds : (int, int)
        Delay bounds (2).
    sigma_u, sigma_y : float
        Trigger thresholds of (9), (19), >= 0.
    variant : iterable of str
        Printed forms from :data:`PRINTED_VARIANTS` to use instead of the corrected ones
        (only to trace the paper's numbers; the trajectory test refutes them).
    structure : Lemma2Structure, optional
        Reuse a precomputed structure for the same plant and bounds.

    Returns
    -------
    InterconnectedModel

    Raises
    ------
    DesignError
        Bad bounds, σ, variant or gains (non-Schur, wrong shape).

    Examples
    --------
    >>> from etpc.scenario import load_scenario
    >>> from etpc.runner import plant_from, gains_from
    >>> scn = load_scenario("example1")
    >>> ms = interconnected_model(plant_from(scn), gains_from(scn), (2, 2), (2, 2), 3e-4, 3e-5)
    >>> ms.channels, ms.blocks["A"].shape
    (('eta', 'rho', 'nu'), (1, 6, 6))
    """
    bad = sorted(set(variant) - set(PRINTED_VARIANTS))
    if bad:
        raise DesignError(f"variant: unknown {bad[0]!r}; accepts {', '.join(PRINTED_VARIANTS)}")
    su = checks.sigma(sigma_u, "trigger.sigma_u", error=DesignError)
    sy = checks.sigma(sigma_y, "trigger.sigma_y", error=DesignError)
    if structure is None:
        structure = lemma2_structure(plant, sc_bounds, ca_bounds)
    try:
        g = gains.checked(plant)
        Kw = (k_w_steady_state(plant, structure.art.k_z(g.K), structure.art)
              if g.Kw is None else g.Kw)
    except ModelError as exc:
        raise DesignError(str(exc)) from None
    channels = active_channels(structure, su, sy)
    blocks = restrict(ms_blocks(structure, g.K, g.L, Kw, su, sy, tuple(variant)), structure,
                      channels)
    return InterconnectedModel(structure, g.K, g.L, Kw, su, sy, channels, blocks)
