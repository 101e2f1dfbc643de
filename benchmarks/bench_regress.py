"""Roll-tracking regression: cost, false-alarm rate on null changes, detection of ±5 % changes.

``python benchmarks/bench_regress.py [--nulls K] [--power] [--baseline FILE] [--scenario S]``
compares scenario S (default experiment3) of the baseline (default
``tests/baselines/default.json``) with:

* K null candidates, each a fresh set of initial-state jitters (jitter index 4 + k, never in
  the baseline): the fraction of regress runs with any figure flagged is the measured
  family-wise false-alarm rate; all unadjusted p-values are kept too, since their
  distribution shows whether the t-test is calibrated on the chaotic figures (under the null,
  P(p < x) <= x);
* ``--power``: every physical key at -5 % and +5 % (detection table with the most significant
  figure and its effect).

Prints the figures and writes them to ``out/bench/regress.json`` (untracked). The wall time of
one regress run (members per second) is printed first.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from etpc.scenario import load_raw
from etpc.testbed.regression import compare_run, decide, ensemble

KEYS = ("thrust_constant", "torque_constant", "arm_length", "roll_inertia", "pitch_inertia",
        "yaw_inertia", "mass", "motor_time_constant", "damping")


def regress_rows(data, runs, overrides, index):
    """Rows of one regress run (candidates with jitter ``index``), Holm applied."""
    n = len(data["seeds"])
    rows = []
    for run in runs:
        scn = load_raw(run["scn"], overrides, run["scenario"])
        cand = ensemble(scn, run["kind"], data["seeds"], [index])
        rows += compare_run(run, cand, n)
    return decide(rows, n, data["jitters"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="tests/baselines/default.json")
    ap.add_argument("--scenario", default="experiment3")
    ap.add_argument("--nulls", type=int, default=20)
    ap.add_argument("--power", action="store_true")
    ap.add_argument("--out", default="out/bench/regress.json")
    args = ap.parse_args(argv)
    data = json.loads(Path(args.baseline).read_text())
    runs = [r for r in data["runs"] if r["scenario"] == args.scenario]
    members = len(data["seeds"]) * len(runs)
    report = {"scenario": args.scenario, "seeds": len(data["seeds"]), "runs": len(runs)}
    start = time.perf_counter()
    rows = regress_rows(data, runs, [], data["jitters"])
    wall = time.perf_counter() - start
    sim = members * runs[0]["scn"]["run"]["duration"]
    print(f"one regress run of {args.scenario}: {members} members, {wall:.1f} s wall "
          f"({sim / wall:.0f}x real time, measured under load)")
    report.update(wall_s=wall, members=members, figures=len(rows))
    flagged, pvals = [], []
    for k in range(args.nulls):
        rows = regress_rows(data, runs, [], data["jitters"] + 1 + k)
        flagged.append(sum(r.changed for r in rows))
        pvals += [r.p for r in rows]
        print(f"null {k + 1}/{args.nulls}: {flagged[-1]} of {len(rows)} figures flagged",
              flush=True)
    if args.nulls:
        p = np.array(pvals)
        report["nulls"] = {"runs": args.nulls, "runs_with_alarm": int(np.count_nonzero(flagged)),
                           "p_below": {str(x): float(np.mean(p < x))
                                       for x in (0.001, 0.01, 0.05, 0.2)}}
        print(f"false alarms: {report['nulls']['runs_with_alarm']} of {args.nulls} null regress "
              f"runs; unadjusted P(p < x): {report['nulls']['p_below']}")
    if args.power:
        table = []
        base = runs[0]["scn"]["testbed"]
        for key in KEYS:
            for factor in (0.95, 1.05):
                value = base[key] * factor
                rows = regress_rows(data, runs, [(f"testbed.{key}", repr(value))],
                                    data["jitters"])
                changed = [r for r in rows if r.changed]
                top = min(rows, key=lambda r: (r.p_holm, r.p, -abs(r.dz)))   # most significant
                table.append({"key": key, "factor": factor, "changed": len(changed),
                              "figures": len(rows), "top": f"{top.label} {top.metric}",
                              "top_rel": top.rel, "top_dz": top.dz, "top_p_holm": top.p_holm})
                print(f"{key} x{factor}: {'DETECTED' if changed else 'not flagged'} "
                      f"({len(changed)} figures); most significant: {top.label} {top.metric} "
                      f"{top.rel:+.3g} % (d_z {top.dz:.3g}, p Holm {top.p_holm:.2g})",
                      flush=True)
        report["power"] = table
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1, default=float))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
