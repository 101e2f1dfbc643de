"""Mutation check of the design numerics: every listed mutation must make a test fail.

Each mutation replaces one exact snippet (it must occur exactly once) in a *temporary copy*
of the worktree's sources, runs the tests that guard it there, and is reported ``killed``
(the tests failed) or ``SURVIVED``. Tracked files are never modified: the copy lives under a
fresh temporary directory, laid out as an importable ``etpc`` package (``design/`` and
``testbed/`` mapped to ``etpc.design`` / ``etpc.testbed`` as in pyproject.toml) that
``PYTHONPATH`` puts ahead of the editable install. An unmutated baseline run must pass first.

Usage::

    python benchmarks/mutate_design.py            # all mutations
    python benchmarks/mutate_design.py gamma_x3   # only the named ones

Exit status 0 when every mutation was killed, 1 otherwise. Not collected by pytest.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str          # worktree-relative source file
    old: str
    new: str
    tests: tuple       # pytest arguments (relative to the copy)
    what: str


OLD_KW = """    Minv = np.linalg.inv(np.eye(plant.n) - plant.A - art.B_tilde @ Kz)
    left = np.eye(plant.n) - art.Gamma1 @ Kz
    T = plant.Cs @ (left @ Minv @ art.B_tilde - art.Gamma1)
    k_w = np.linalg.lstsq(T, -plant.Cs @ left @ Minv @ plant.F, rcond=None)[0]
"""

MUTATIONS = [
    Mutation("kw_F_is_B", "etpc/steady_state.py",
             "rhs = np.vstack([plant.F, np.zeros((ps, plant.q))])",
             "rhs = np.vstack([plant.B[:, :plant.q], np.zeros((ps, plant.q))])",
             ("tests/test_steady_state.py",), "K_w with F replaced by B[:, :q]"),
    Mutation("kw_resolvent", "etpc/steady_state.py", "    k_w = U - Kz @ Z\n", OLD_KW,
             ("tests/test_steady_state.py", "-k", "nulls"),
             "K_w through the closed-loop resolvent (the cancellation-prone formula)"),
    Mutation("kw_gamma1_sign", "etpc/steady_state.py",
             "[plant.Cs, -plant.Cs @ art.Gamma1]", "[plant.Cs, plant.Cs @ art.Gamma1]",
             ("tests/test_design_ccl.py", "-k", "steady_state_maps or verified"),
             "steady-state condition with +C_sΓ₁ (x = z + Γ₁u)"),
    Mutation("ccl_kw_map", "design/gains.py", "    return Z, U\n", "    return Z, 1.01 * U\n",
             ("tests/test_design_ccl.py", "-k", "steady_state_maps or verified"),
             "the CCL's affine K_w map off the steady state by 1 %"),
    Mutation("gamma_x3", "design/theorem1.py",
             'return Theorem1Result("feasible", float(np.sqrt(rho)),',
             'return Theorem1Result("feasible", 3 * float(np.sqrt(rho)),',
             ("tests/test_design_theorem1.py", "-k", "pinned"), "reported γ times 3"),
    Mutation("solver_error_infeasible", "design/lmi.py",
             'return SolveOutcome(f"solver_error: {str(exc).splitlines()[0]}", None, None, wall,',
             'return SolveOutcome("infeasible", None, None, wall,',
             ("tests/test_design_theorem1.py", "-k", "failure or failed"),
             "a solver exception reported as infeasible"),
    Mutation("inaccurate_infeasible", "design/theorem1.py",
             'verdict = "infeasible" if "infeasible" in statuses else "failed"',
             'verdict = "infeasible" if any("infeasible" in s for s in statuses) else "failed"',
             ("tests/test_design_theorem1.py", "-k", "inaccurate"),
             "infeasible_inaccurate accepted as an infeasibility certificate"),
    Mutation("margin_absolute", "design/theorem1.py",
             "(margin * rho_scale if j < nth else pd_margin)",
             "(margin if j < nth else pd_margin)",
             ("tests/test_design_theorem1.py", "-k", "inflate"),
             "an absolute strictness margin on Θ_d"),
    Mutation("no_certify_tightening", "design/theorem1.py",
             "        rho_min = smallest_rho(base, q)\n",
             "        rho_min = 1.01 * smallest_rho(base, q)\n",
             ("tests/test_design_theorem1.py", "-k", "certified"),
             "reported ρ 1 % above the smallest certified value"),
    Mutation("mu_off", "design/hinf.py", "    C = np.hstack(list(taps))\n",
             "    C = 0.9 * np.hstack(list(taps))\n",
             ("tests/test_design_lemma2.py", "-k", "pi_fir or mu"),
             "μ of (67) 10 % low"),
    Mutation("hinf_no_level_set", "design/hinf.py",
             "angles = _crossings(A, B, C, D, level, circle_tol=1e-7)",
             "angles = _crossings(A, B, C, D, level, circle_tol=0.0)",
             ("tests/test_design_hinf.py",),
             "H∞ level set never finds crossings (peak from a few frequencies only)"),
    Mutation("lower_bound_wrong_channel", "design/bounds.py",
             'return {"closed_loop": float(closed), "delta_zero": float(zero)}',
             'return {"closed_loop": float(zero), "delta_zero": float(zero)}',
             ("tests/test_design_ccl.py", "-k", "cli_analyze_json"),
             "the closed-loop bound computed on M_S with ν ≡ 0"),
]


def _copy_tree(dest: Path) -> Path:
    """Sources laid out as an importable package under ``dest/src``; returns ``dest``."""
    src = dest / "src"
    shutil.copytree(ROOT / "etpc", src / "etpc", ignore=shutil.ignore_patterns("__pycache__"))
    for sub in ("design", "testbed"):
        shutil.copytree(ROOT / sub, src / "etpc" / sub,
                        ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "tests", dest / "tests", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy2(ROOT / "pyproject.toml", dest / "pyproject.toml")
    return dest


def _target(dest: Path, path: str) -> Path:
    top, _, rest = path.partition("/")
    return dest / "src" / "etpc" / (rest if top == "etpc" else path)


def _run(dest: Path, tests) -> tuple[bool, str]:
    """(passed, the first FAILED/ERROR line of pytest's summary)."""
    env = dict(os.environ, PYTHONPATH=str(dest / "src"), MUJOCO_GL="egl",
               PYTHONDONTWRITEBYTECODE="1")
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-rfE",
           *tests]
    out = subprocess.run(cmd, cwd=dest, env=env, capture_output=True, text=True)
    first = next((line for line in out.stdout.splitlines()
                  if line.startswith(("FAILED", "ERROR"))), "")
    return out.returncode == 0, first[:150]


def _check_isolated(dest: Path):
    env = dict(os.environ, PYTHONPATH=str(dest / "src"))
    code = ("import etpc, etpc.design.theorem1 as t, etpc.steady_state as s;"
            "print(etpc.__file__, t.__file__, s.__file__)")
    files = subprocess.run([sys.executable, "-c", code], cwd=dest, env=env, capture_output=True,
                           text=True, check=True).stdout.split()
    if not all(f.startswith(str(dest)) for f in files):
        raise SystemExit(f"mutate_design: the copy is not what Python imports: {files}")


def main(argv=None) -> int:
    names = set(sys.argv[1:] if argv is None else argv)
    chosen = [m for m in MUTATIONS if not names or m.name in names]
    unknown = names - {m.name for m in MUTATIONS}
    if unknown:
        print(f"mutate_design: unknown mutation {sorted(unknown)[0]!r}; accepts "
              f"{', '.join(m.name for m in MUTATIONS)}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="etpc-mutate-") as tmp:
        dest = _copy_tree(Path(tmp))
        _check_isolated(dest)
        baseline = sorted({a for m in chosen for a in m.tests if a.startswith("tests/")})
        if not _run(dest, baseline)[0]:
            print("mutate_design: the unmutated tests fail; fix them first", file=sys.stderr)
            return 2
        survivors = []
        for m in chosen:
            target = _target(dest, m.path)
            original = target.read_text()
            if original.count(m.old) != 1:
                print(f"{m.name:28s} STALE (snippet found {original.count(m.old)} times)")
                survivors.append(m.name)
                continue
            target.write_text(original.replace(m.old, m.new))
            try:
                passed, failed = _run(dest, m.tests)
            finally:
                target.write_text(original)
            killed = not passed
            print(f"{m.name:26s} {'killed' if killed else 'SURVIVED'}  {m.what}", flush=True)
            if failed:
                print(f"{'':26s}   by {failed}", flush=True)
            if not killed:
                survivors.append(m.name)
    print(f"{len(chosen) - len(survivors)}/{len(chosen)} killed"
          + (f"; survivors: {', '.join(survivors)}" if survivors else ""))
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
