"""Scenario keys of the ``design`` section (Theorem 1 and the CCL algorithm of Section 5.1).

Light on purpose: imported by :mod:`etpc.scenario` on every load, it imports neither cvxpy nor
any solver.
"""

from __future__ import annotations

# The checkers are etpc's own, so design keys read and fail exactly like every other key.
from etpc.scenario import Field, _choice, _integer, _number, register_section

__all__ = ["DESIGN_SECTION", "SOLVER_CHOICES"]

SOLVER_CHOICES = ("auto", "CVXOPT", "CLARABEL", "SCS")


DESIGN_SECTION = {
    "beta": Field(_number(0, 1, lo_open=True), 0.996,
                  "decay rate β of Theorem 1 (V_{k+1} < β² V_k); the paper uses 0.996",
                  "a number in (0, 1]"),
    "solver": Field(_choice(*SOLVER_CHOICES), "auto",
                    "SDP solver for the LMIs; auto: CLARABEL (fastest measured), then CVXOPT "
                    "when Clarabel returns no verified point",
                    "\"auto\", \"CVXOPT\", \"CLARABEL\" or \"SCS\""),
    "margin": Field(_number(0), 1e-7,
                    "strictness margin: Θ_d ≼ −margin·I in the scaled coordinates",
                    "a number >= 0"),
    "pd_margin": Field(_number(0), 1e-7,
                       "strictness margin: P⁻¹ and the multipliers ≽ pd_margin·I (scaled)",
                       "a number >= 0"),
    "ccl": {
        "iterations": Field(_integer(1), 20, "maximum number of CCL iterations (step vi)",
                            "a whole number >= 1"),
        "delta_sigma_u": Field(_number(0), 1e-3, "increment δ_σ^u of σ_u per iteration",
                               "a number >= 0"),
        "delta_sigma_y": Field(_number(0), 3e-4, "increment δ_σ^y of σ_y per iteration",
                               "a number >= 0"),
        "delta_beta": Field(_number(0), 0.0, "decrement δ_β of β per iteration (step iii)",
                            "a number >= 0"),
        "delta_gamma": Field(_number(-1, 0, lo_open=True), -0.2,
                             "relative change of the γ target per iteration, γ ← γ (1 + δ_γ) "
                             "(< 0 improves γ; relative so that it fits any γ scale)",
                             "a number in (-1, 0]"),
        "divisor": Field(_number(1, lo_open=True), 2.0,
                         "h of steps (iv)-(v): increments are divided by h after a failure",
                         "a number > 1"),
        "m1": Field(_number(0, 1), 0.5,
                    "step (v) mixing P = m1 P* + (1 − m1) Q*⁻¹ (recorded as mixed_check; "
                    "acceptance is Theorem 1 re-solved)", "a number in [0, 1]"),
        "m2": Field(_number(0, 1), 0.5, "step (v) mixing Ω_y = m2 Ω_y* + (1 − m2) X_y*⁻¹",
                    "a number in [0, 1]"),
        "k_w": Field(_choice("steady_state", "free"), "steady_state",
                     "K_w of a CCL design: tied to K by the affine steady-state map "
                     "(docs/theory.md §5), or a free LMI variable",
                     "\"steady_state\" or \"free\""),
        "min_step": Field(_number(0, 1, lo_open=True), 1e-3,
                          "stop when every increment has shrunk below min_step × its start",
                          "a number in (0, 1]"),
    },
}

register_section("design", DESIGN_SECTION)
