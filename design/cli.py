"""``etpc design analyze`` (Theorem 1) and ``etpc design ccl`` (Section 5.1) subcommands.

Light at import: cvxpy and the solvers are imported when a command runs. Bad scenarios, bad
gains and bad design keys exit with status 2 and one line. A solver failure (verdict
``failed``) is an error too: the summary is printed, then one line and exit status 2; an
infeasibility certificate is an answer (exit 0).
"""

from __future__ import annotations

__all__ = ["register"]

OBJECTIVES = {"sigma_u": "delta_sigma_u", "sigma_y": "delta_sigma_y", "beta": "delta_beta",
              "gamma": "delta_gamma"}


def register(subparsers):
    from etpc.cli import add_scenario_args
    p = subparsers.add_parser("design", help="Theorem 1 analysis and CCL co-design (cvxpy)")
    sub = p.add_subparsers(dest="design_command", required=True, parser_class=type(p))
    a = sub.add_parser("analyze", help="Theorem 1 / Remark 4: feasibility and minimal γ")
    add_scenario_args(a)
    a.set_defaults(func=cmd_analyze)
    c = sub.add_parser("ccl", help="CCL co-design of K, ℒ, K_w, σ_u, σ_y (Section 5.1)")
    add_scenario_args(c)
    c.add_argument("--maximize", metavar="LIST", help="comma list of sigma_u, sigma_y")
    c.add_argument("--minimize", metavar="LIST", help="gamma (and/or beta's decrement)")
    c.add_argument("--iterations", type=int, metavar="N", help="override design.ccl.iterations")
    c.add_argument("--out", metavar="PATH.toml", help="write the designed scenario")
    c.set_defaults(func=cmd_ccl)


#: Memory and solver time per SC delay of Theorem 1's LMIs (one block per d in [h1, h2]),
#: measured on the examples (about 0.8 MB and 0.15 s each; linear in the delay count).
LMI_BLOCK_BYTES = 1.0e6
LMI_BLOCK_SECONDS = 0.2


def design_costs(scn, solves=1):
    """:class:`etpc.budget.Cost` of ``solves`` Theorem 1 problems of a scenario."""
    from etpc.budget import Cost, link_h2
    h2, key = link_h2(scn, "sc")
    bounds = scn["network"]["sc"]["bounds"]
    blocks = h2 - (bounds[0] if bounds != "auto" else 0) + 1
    return [Cost(key, LMI_BLOCK_BYTES * blocks, LMI_BLOCK_SECONDS * blocks * solves,
                 f"{blocks} LMI blocks, one per SC delay" + (f", {solves} solves" if solves > 1
                                                            else ""))]


def _setup(args, ccl=False):
    """Scenario, plant, gains, bounds and solver, with every input error as a CliError."""
    from etpc.cli import CliError, check_run_budget, scenario_from_args
    from etpc.runner import gains_from, links_from, plant_from
    scn = scenario_from_args(args)
    out = getattr(args, "out", None)
    if out:
        from etpc.io.outputs import OutputError, check_output_file
        try:
            check_output_file(out, "--out", (".toml",))
        except OutputError as exc:
            raise CliError(str(exc)) from None
    # CCL: a few Theorem 1 problems per iteration (steps ii-v), plus the start and the end
    iterations = getattr(args, "iterations", None) or scn["design"]["ccl"]["iterations"]
    check_run_budget(scn, design_costs(scn, 2 * iterations + 1 if ccl else 1), kinds=())
    try:
        plant = plant_from(scn)
        sc, ca = links_from(scn)
        gains = gains_from(scn).checked(plant)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    solver = scn["design"]["solver"]
    return scn, plant, gains, sc.bounds, ca.bounds, solver


def _k_w_report(plant, gains, structure):
    """``k_w_condition`` (None when K_w was given) and ``k_w_source`` for the JSON summary."""
    from etpc.steady_state import k_w_solution
    if gains.Kw is not None:
        return {"k_w_source": "given", "k_w_condition": None}
    sol = k_w_solution(plant, structure.art.k_z(gains.K), structure.art)
    return {"k_w_source": "steady_state", "k_w_condition": sol.condition}


def cmd_analyze(args):
    import warnings

    from etpc.cli import CliError, print_json

    from .bounds import gamma_lower_bounds
    from .interconnection import interconnected_model
    from .theorem1 import theorem1
    scn, plant, gains, scb, cab, solver = _setup(args)
    d = scn["design"]
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            model = interconnected_model(plant, gains, scb, cab, scn["trigger"]["sigma_u"],
                                         scn["trigger"]["sigma_y"])
        res = theorem1(model, d["beta"], solver, d["margin"], d["pd_margin"])
    except ValueError as exc:
        raise CliError(str(exc)) from None
    out = res.as_dict()
    bounds = gamma_lower_bounds(model)
    out.update(scenario=scn["name"], sc_bounds=list(scb), ca_bounds=list(cab),
               k_w=model.Kw.tolist(), **_k_w_report(plant, gains, model.structure),
               hinf_closed_loop=bounds["closed_loop"], hinf_delta_zero=bounds["delta_zero"],
               warnings=[str(w.message) for w in caught])
    if args.json:
        print_json(out)
    else:
        print(f"scenario {scn['name']}: Theorem 1, SC delays {scb[0]}..{scb[1]}, "
              f"CA {cab[0]}..{cab[1]}")
        gamma = "-" if res.gamma is None else f"{res.gamma:.6g}"
        cond = "-" if out["k_w_condition"] is None else f"{out['k_w_condition']:.3g}"
        for key, val in (("verdict", res.verdict), ("status", res.status), ("gamma", gamma),
                         ("‖w→y_s‖∞ loop", f"{bounds['closed_loop']:.6g} (closed loop, σ = 0)"),
                         ("‖w→y_s‖∞ Δ=0", f"{bounds['delta_zero']:.6g} (M_S with w̄ = 0)"),
                         ("beta", res.beta), ("sigma_u", res.sigma_u),
                         ("sigma_y", res.sigma_y), ("K_w condition", cond),
                         ("solver", f"{res.solver} ({res.solve_s:.3f} s in solver)")):
            print(f"  {key:16s} {val}")
        for w in out["warnings"]:
            print(f"  warning: {w}")
    if res.verdict == "failed":
        raise CliError(f"design.solver: {res.solver} failed ({res.status}); no answer "
                       "(try another design.solver or design.margin)")


def _settings(scn, args):
    from etpc.cli import CliError

    from .ccl import CCLSettings
    knobs = dict(scn["design"]["ccl"])
    chosen = []
    for flag in ("maximize", "minimize"):
        for name in filter(None, (getattr(args, flag) or "").split(",")):
            name = name.strip()
            allowed = ("sigma_u", "sigma_y") if flag == "maximize" else ("gamma", "beta")
            if name not in allowed:
                raise CliError(f"--{flag}: unknown objective {name!r}; accepts "
                               f"{', '.join(allowed)}")
            chosen.append(name)
    if chosen:
        for name, key in OBJECTIVES.items():
            if name not in chosen:
                knobs[key] = 0.0
    if args.iterations is not None:
        if args.iterations < 1:
            raise CliError(f"--iterations: expected a whole number >= 1, got {args.iterations}")
        knobs["iterations"] = args.iterations
    return CCLSettings(**knobs)


def cmd_ccl(args):
    from etpc.cli import CliError, print_json

    from .ccl import ccl
    scn, plant, gains, scb, cab, solver = _setup(args, ccl=True)
    settings = _settings(scn, args)
    d = scn["design"]
    trig = scn["trigger"]
    try:
        res = ccl(plant, gains, scb, cab, trig["sigma_u"], trig["sigma_y"], d["beta"], settings,
                  solver, d["margin"], d["pd_margin"])
    except ValueError as exc:
        raise CliError(str(exc)) from None
    out = res.as_dict()
    out.update(scenario=scn["name"], sc_bounds=list(scb), ca_bounds=list(cab), out=None)
    if args.out and res.verified:
        _write_design(args.out, scn, res)
        out["out"] = args.out
    if args.json:
        print_json(out)
    else:
        _print_ccl(scn, res)
    if args.out and not res.verified:
        raise CliError(f"--out: not written, the starting design is not verified by "
                       f"Theorem 1 ({res.start.status})")


def _print_ccl(scn, res):
    trig = scn["trigger"]
    start = "-" if res.start.gamma is None else f"{res.start.gamma:.6g}"
    print(f"scenario {scn['name']}: CCL, {len(res.history)} iterations, "
          f"verified {res.verified}, improved {res.improved}")
    print(f"  start   gamma {start}  sigma_u {trig['sigma_u']:.4g}  sigma_y {trig['sigma_y']:.4g}")
    if res.verified:
        print(f"  design  gamma {res.gamma:.6g}  sigma_u {res.sigma_u:.4g}  "
              f"sigma_y {res.sigma_y:.4g}  beta {res.beta:.4g}")
        print(f"  K {res.K.tolist()}  L {res.L.ravel().tolist()}  K_w {res.Kw.tolist()}")
    if res.interrupted:
        print("  interrupted: the design above is the best verified so far")


def _write_design(path, scn, res):
    import copy

    from etpc.toml_dump import write_toml
    new = copy.deepcopy(scn)
    new["name"] = f"{scn['name']}-ccl"
    new["description"] = (f"CCL design from {scn['name']}: γ = {res.gamma:.4g} "
                          f"(Theorem 1, β = {res.beta:.4g})")
    c = new["controller"]
    c.update(K=res.K.tolist(), L=res.L.tolist(), k_w=res.Kw.tolist(), paper_k_w=None)
    a = res.analysis
    new["trigger"].update(sigma_u=float(res.sigma_u), sigma_y=float(res.sigma_y))
    if a.Omega_u is not None:
        new["trigger"]["omega_u"] = a.Omega_u.tolist()
    if a.Omega_y is not None:
        new["trigger"]["omega_y"] = a.Omega_y.tolist()
    new["design"]["beta"] = float(res.beta)
    write_toml(path, new, header=f"Written by `etpc design ccl {scn['name']}`.")
