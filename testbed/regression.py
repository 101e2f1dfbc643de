"""Golden roll-tracking figures of the built-in experiments, and their comparison.

``python -m etpc.testbed.regression tests/golden_testbed.json`` recomputes the figures of
:func:`testbed.metrics.tracking_metrics` for every run of :data:`SCENARIOS` (fixed seeds, as
in the TOML files) and writes them with :data:`TOLERANCES`; ``tests/test_testbed_regression.py``
fails when a run moves outside them. Regenerate only after checking that a change is an
improvement (the diff of the JSON is the review).
"""

from __future__ import annotations

import json
import sys

__all__ = ["SCENARIOS", "TOLERANCES", "compute", "compare", "main"]

SCENARIOS = ("experiment1", "experiment2")

# absolute tolerances, except "relative" ones (fraction of the golden value)
TOLERANCES = {
    "overshoot": 2.0,             # percentage points of the step
    "settling_time": 0.3,         # s
    "peak_error": 0.1,            # relative
    "steady_state_error": 5e-4,   # rad (the encoder's count is 7.7e-4 rad)
    "iae": 0.05,                  # relative
    "sc_rate": 0.02,              # transmissions per sample
    "ca_rate": 0.03,
}


def compute(name):
    """``{label: tracking metrics}`` of every run of built-in scenario ``name``."""
    from etpc.scenario import load_scenario

    from .experiments import run_experiment
    from .metrics import tracking_metrics
    scn = load_scenario(name)
    return {label: tracking_metrics(res, scn["plant"]["Ts"])
            for label, res in run_experiment(scn).items()}


def _close(key, got, want, tol):
    if want is None or got is None:
        return got is None and want is None
    limit = tol[key] * abs(want) if key in ("peak_error", "iae") else tol[key]
    return abs(got - want) <= limit


def compare(actual, golden, tol=None):
    """Messages naming every figure of ``actual`` outside ``tol`` of ``golden`` (empty: pass).

    Examples
    --------
    >>> g = {"run": {"steps": [], "disturbance": [], "iae": 1.0, "sc_rate": 0.1,
    ...              "ca_rate": 0.2, "stable": True}}
    >>> compare(g, g)
    []
    >>> compare({"run": dict(g["run"], iae=1.2)}, g)
    ['run: iae 1.2 vs golden 1 (tolerance 0.05 relative)']
    """
    tol = TOLERANCES if tol is None else tol
    out = []
    for label, want in golden.items():
        got = actual.get(label)
        if got is None:
            out.append(f"{label}: missing run")
            continue
        if got["stable"] != want["stable"]:
            out.append(f"{label}: stable {got['stable']} vs golden {want['stable']}")
        for key in ("iae", "sc_rate", "ca_rate"):
            if not _close(key, got[key], want[key], tol):
                kind = "relative" if key == "iae" else "absolute"
                out.append(f"{label}: {key} {got[key]:.6g} vs golden {want[key]:.6g} "
                           f"(tolerance {tol[key]:g} {kind})")
        for group, keys in (("steps", ("overshoot", "settling_time")),
                            ("disturbance", ("peak_error", "steady_state_error"))):
            if len(got[group]) != len(want[group]):
                out.append(f"{label}: {len(got[group])} {group} vs golden {len(want[group])}")
                continue
            for i, (g, w) in enumerate(zip(got[group], want[group])):
                for key in keys:
                    if not _close(key, g[key], w[key], tol):
                        out.append(f"{label}: {group}[{i}] (t = {w['t']:g} s) {key} "
                                   f"{g[key]} vs golden {w[key]} (tolerance {tol[key]:g})")
    return out


def main(argv=None):
    """Write the golden file named on the command line."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m etpc.testbed.regression PATH.json", file=sys.stderr)
        return 2
    data = {"tolerances": TOLERANCES, "runs": {name: compute(name) for name in SCENARIOS}}
    from etpc.io.outputs import write_text
    write_text(argv[0], json.dumps(data, indent=1) + "\n")
    print(f"wrote {argv[0]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
