"""Theorem 1: γ is an upper bound (docs/theory.md, section 9.3), forms agree (section 9b),
statuses, bad input."""

import numpy as np
import pytest
from scipy.linalg import block_diag

from etpc.design import lmi
from etpc.design.hinf import hinf_norm
from etpc.design.interconnection import DesignError, interconnected_model
from etpc.design.theorem1 import Theorem1Problem, _weights, theorem1
from etpc.model import Gains, ModelError, Plant
from etpc.runner import gains_from, links_from, plant_from
from etpc.scenario import load_scenario


def model_of(name, overrides=(), sigma=None):
    scn = load_scenario(name, list(overrides))
    sc, ca = links_from(scn)
    su, sy = (scn["trigger"]["sigma_u"], scn["trigger"]["sigma_y"]) if sigma is None else sigma
    return interconnected_model(plant_from(scn), gains_from(scn), sc.bounds, ca.bounds, su, sy)


def lower_bounds(model):
    """Exact H∞ norms at σ = 0, per constant SC delay, built here independently of
    design.bounds: M_S's w → y_s channel with w̄ = 0, and the same loop closed with the true
    Π of (67) (ν = Π/μ, Π from the taps and C_s directly), which Theorem 1 also covers."""
    b, s = model.blocks, model.structure
    taps = s.taps
    out = []
    assert model.channels[-1] == "nu"
    m = model.K.shape[0]
    # u_d = [K_z, −I, −𝒦] ξ + K_w w at σ = 0: the last ȳ rows (the ν channel's input).
    Hud, Jud = b["H"][-m:], b["J"][-m:]
    for A in b["A"]:
        out.append(hinf_norm(A, b["F"], b["Cs"]))
        # Augment with the u_d history: b_k = [u_{d,k−1}; ...; u_{d,k−F}].
        nx, F = A.shape[0], len(taps)
        Aa = np.zeros((nx + F * m, nx + F * m))
        Aa[:nx, :nx] = A
        Aa[nx:nx + m, :nx] = Hud
        Aa[nx + m:, nx:nx + (F - 1) * m] = np.eye((F - 1) * m)
        Ba = np.vstack([b["F"], Jud, np.zeros(((F - 1) * m, Jud.shape[1]))])
        Ca = np.hstack([b["Cs"], s.plant.Cs @ np.hstack(list(taps))])
        out.append(hinf_norm(Aa, Ba, Ca))
    return out


# Constant CA delay (τ_CA = 0) so that w_d = 0 in the LTI loop; Example 1 with a varying SC
# delay is infeasible (docs/design.md), Example 2 is not.
CASES = [("example1", ()), ("example1-designed", ()),
         ("example2", (("network.sc.delay", "5"), ("network.ca.delay", "5"))),
         ("example2", (("network.sc.delay", "[1, 3]"), ("network.ca.delay", "3")))]


@pytest.mark.parametrize("name,overrides", CASES)
def test_gamma_is_at_least_the_exact_hinf_norm(name, overrides):
    lb = max(lower_bounds(model_of(name, overrides, sigma=(0.0, 0.0))))
    assert lb > 0
    for sigma in (None, (0.0, 0.0)):
        res = theorem1(model_of(name, overrides, sigma), 0.996)
        assert res.feasible, res.status
        assert res.gamma >= lb * (1 - 1e-9)


def test_schur_form_26_agrees():
    model = model_of("example1")
    res = theorem1(model, 0.996)
    mults = {"Omega_u": res.Omega_u, "Omega_y": res.Omega_y}
    b, dims = model.blocks, model.structure.dims()

    def form26(rho):
        """(26) rebuilt from (73)-(76): P = X⁻¹, W_1 = W_w̄⁻¹, W_2 = W_ȳ⁻¹."""
        P = res.P
        Ww, Wy = _weights(model.layout, mults)
        W1, W2 = np.linalg.inv(Ww), np.linalg.inv(Wy)
        q, ps = dims["w"], dims["ys"]
        A, G = b["A"][0], b["G"][0]
        top = block_diag(-0.996 ** 2 * P, -W1, -rho * np.eye(q))
        right = np.vstack([np.hstack([P @ A.T, P @ b["H"].T, P @ b["Cs"].T]),
                           np.hstack([W1 @ G.T, W1 @ b["D"].T, W1 @ b["Ds"].T]),
                           np.hstack([b["F"].T, b["J"].T, np.zeros((q, ps))])])
        low = block_diag(-P, -W2, -np.eye(ps))
        M = np.block([[top, right], [right.T, low]])
        return np.linalg.eigvalsh(0.5 * (M + M.T)).max()

    assert res.worst_eig < 0 and form26(res.rho) < 0
    # Below the exact H∞ norm no multiplier can work: both forms reject it.
    rho_bad = 0.25 * max(lower_bounds(model_of("example1", sigma=(0, 0)))) ** 2
    pb = Theorem1Problem(model.structure, model.channels)
    x = pb.packing.pack({"X": res.lyapunov, "Omega_u": res.Omega_u, "Omega_y": res.Omega_y,
                         "rho": rho_bad})
    assert pb.check(model.blocks, 0.996, x) > 0 and form26(rho_bad) > 0


def test_solvers_agree_on_example1():
    model = model_of("example1")
    pb = Theorem1Problem(model.structure, model.channels)
    gammas = [pb.solve(model, 0.996, s).gamma for s in ("CLARABEL", "CVXOPT")]
    assert gammas[0] == pytest.approx(gammas[1], rel=1e-4)


def test_affine_coefficients_are_exact():
    model = model_of("example2", (("network.sc.delay", "[1, 3]"),))
    pb = Theorem1Problem(model.structure, model.channels)
    ev = lambda x: pb.evaluate(model.blocks, 0.99, x)  # noqa: E731
    F0, F = lmi.affine_coefficients(ev, pb.packing.size)
    x = np.random.default_rng(0).normal(size=pb.packing.size)
    for f0, f, M in zip(F0, F, ev(x)):
        assert np.allclose((f0 + f @ x).reshape(M.shape, order="F"), M, atol=1e-9)


def test_infeasible_is_a_certificate_not_a_failure():
    for solver in ("CLARABEL", "CVXOPT"):
        res = theorem1(model_of("example2"), 0.996, solver)   # 1 <= d <= 17 on both links
        assert res.verdict == "infeasible" and res.status == "infeasible", res.status
        assert not res.feasible and res.gamma is None and res.P is None


def test_solver_failure_is_an_error_not_infeasible(monkeypatch):
    import cvxpy as cp

    def boom(self, **kw):
        raise cp.error.SolverError("synthetic failure")
    monkeypatch.setattr(cp.Problem, "solve", boom)
    res = theorem1(model_of("example1"), 0.996)
    assert res.verdict == "failed" and res.status.startswith("solver_error")
    assert res.gamma is None and not res.feasible
    assert all(s.startswith("solver_error") for s in res.solves)


def test_inaccurate_is_a_failure_not_infeasible(monkeypatch):
    """A solver that stops at infeasible_inaccurate has not proved anything."""
    from etpc.design.lmi import SolveOutcome

    def inaccurate(self, c, F0, F, solver, **options):
        return SolveOutcome("infeasible_inaccurate", None, None, 0.0, 0.0)
    monkeypatch.setattr(lmi.AffineLMIProblem, "solve", inaccurate)
    res = theorem1(model_of("example1"), 0.996)
    assert res.verdict == "failed" and res.gamma is None


def test_cli_solver_failure_exits_with_an_error(monkeypatch, capsys):
    import cvxpy as cp

    from etpc.cli import main

    def boom(self, **kw):
        raise cp.error.SolverError("synthetic failure")
    monkeypatch.setattr(cp.Problem, "solve", boom)
    assert main(["design", "analyze", "example1", "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert "failed" in err and len(err.splitlines()) == 1


@pytest.fixture
def no_solver(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("a solver was called on bad input")
    monkeypatch.setattr(lmi.AffineLMIProblem, "solve", refuse)


def test_bad_input_fails_before_any_solver(no_solver):
    scn = load_scenario("example1")
    p, g = plant_from(scn), gains_from(scn)
    cases = [
        (Gains([[0.5, 0.5]], g.L), (2, 2), (2, 2), 1e-3, "A + BK is not Schur"),
        (Gains(g.K, [[0.0], [0.0], [0.0]]), (2, 2), (2, 2), 1e-3, "not Schur"),
        (Gains([[1.0, 2.0, 3.0]], g.L), (2, 2), (2, 2), 1e-3, "K: expected shape 1x2"),
        (g, (3, 2), (2, 2), 1e-3, "network.sc.bounds"),
        (g, (2, 2), (2, 1), 1e-3, "network.ca.bounds"),
        (g, (2, 2), (2, 2), -1e-3, "trigger.sigma_u"),
    ]
    for gains, scb, cab, su, msg in cases:
        with pytest.raises(DesignError, match=msg.replace("+", r"\+")):
            interconnected_model(p, gains, scb, cab, su, 1e-3)
    model = interconnected_model(p, g, (2, 2), (2, 2), 1e-3, 1e-3)
    for beta in (0.0, 1.5, -0.1):
        with pytest.raises(DesignError, match="design.beta"):
            theorem1(model, beta)
    with pytest.raises(ModelError, match="A: must be invertible"):
        Plant(A=[[1, 0], [0, 0]], B=[0, 1], F=[0, 1], C=[[1, 0]], Cs=[[1, 0]], Ts=0.1)


def test_scs_indefinite_points_end_as_a_failure():
    """SCS returns no certifiable point on this problem: a failure, never a crash, never
    "infeasible" (the problem is feasible: Clarabel certifies it)."""
    from etpc.design.gains import placed_observer
    scn = load_scenario("example2")
    plant = plant_from(scn)
    sc, ca = links_from(scn)
    gains = Gains(gains_from(scn).K, placed_observer(plant, [0.97, 0.975, 0.98]))
    model = interconnected_model(plant, gains, sc.bounds, ca.bounds, 0.0, 0.0)
    pb = Theorem1Problem(model.structure, model.channels)
    good = pb.solve(model, 1.0)
    assert good.feasible and good.solver == "CLARABEL"
    assert max(good.certificate["theta_max_eig"]) < -good.certificate["tolerance"]
    res = pb.solve(model, 1.0, "SCS", options={"max_iters": 2000})
    # SCS stops at optimal_inaccurate here (indefinite X at fewer iterations): no answer.
    assert res.verdict == "failed" and res.status not in ("infeasible", "optimal")
    assert res.gamma is None and res.certificate is None and not res.feasible


# γ of (34) and (35) under the paper's Example 1 settings (d^SC = d^CA = 2, β = 0.996,
# σ of (34): 3e−4 / 3e−5, σ of (35): 9e−3 / 2.4e−3), K_w from the steady state. Derived with
# Clarabel and with CVXOPT (margins 1e−7 and 1e−9, four solves each): all eight certified γ
# agree to 3e−9 relative (4.0574092413..4.0574092450, 3.2578130639..3.2578134358); the
# issue's independent solve agrees to 2e−6. Each is ≥ the exact closed-loop norm 0.2102/0.2099.
PINNED_GAMMA = {"example1": 4.057409, "example1-designed": 3.257813}


@pytest.mark.parametrize("name", sorted(PINNED_GAMMA))
@pytest.mark.parametrize("solver", ["auto", "CVXOPT"])
def test_gamma_is_pinned(name, solver):
    res = theorem1(model_of(name), 0.996, solver)
    assert res.feasible, res.status
    assert res.gamma == pytest.approx(PINNED_GAMMA[name], rel=1e-4)


def test_reported_gamma_is_the_certified_one():
    """ρ = γ² passes the no-margin check; 0.1 % less fails it (γ is the smallest certified)."""
    model = model_of("example1")
    res = theorem1(model, 0.996)
    pb = Theorem1Problem(model.structure, model.channels)
    point = {"X": res.lyapunov, "Omega_u": res.Omega_u, "Omega_y": res.Omega_y}
    thetas = pb.evaluate(model.blocks, 0.996, pb.packing.pack(point | {"rho": res.rho}))
    assert max(np.linalg.eigvalsh(M).max() for M in thetas[:1]) < 0
    assert res.gamma == pytest.approx(np.sqrt(res.rho)) and res.gamma <= res.solver_gamma * (
        1 + 1e-6)
    less = pb.packing.pack(point | {"rho": res.rho * 0.999})
    assert pb.check(model.blocks, 0.996, less) > 0
    cert = res.certificate
    assert len(cert["theta_max_eig"]) == len(res.delays)
    assert max(cert["theta_max_eig"]) < 0 < cert["lyapunov_min_eig"]
    assert min(cert["multiplier_min_eig"].values()) > 0


def test_margin_does_not_inflate_a_small_gamma():
    """Example 2 at d = 1 has γ ≈ 3.2e−3 (ρ ≈ 1e−5): an absolute margin of 1e−7 on Θ_d
    inflated it by 0.6 %; relative margins keep every margin's γ within 1e−4."""
    model = model_of("example2", (("network.sc.delay", "1"), ("network.ca.delay", "1")))
    gammas = [theorem1(model, 0.996, "CLARABEL", margin, margin).gamma
              for margin in (1e-6, 1e-7, 1e-9)]
    assert min(gammas) > 3e-3
    assert max(gammas) == pytest.approx(min(gammas), rel=1e-4)
