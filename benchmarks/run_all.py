"""Run every ``benchmarks/bench_*.py``'s ``measure()``, print one table, write results.json.

Each benchmark module is a script exposing ``measure() -> dict`` (name -> number). Missing
modules are simply not there; one that fails (e.g. MuJoCo not installed) is reported with its
error and the others still run. The JSON (``out/bench/results.json`` unless ``--out``, an
untracked path) holds the machine the figures were measured on.

Run: ``python benchmarks/run_all.py [--only batch sweep ...] [--out PATH]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # the checkout's packages, not an installed copy

__all__ = ["machine_info", "discover", "run", "table", "main"]


def machine_info():
    """CPU, cores, OS and library versions of this machine."""
    import numpy
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = None
    return {"cpu": cpu, "cores": os.cpu_count(), "os": platform.platform(),
            "python": platform.python_version(), "numpy": numpy.__version__,
            "load_average_1min": load, "date": time.strftime("%Y-%m-%d %H:%M:%S %Z")}


def discover():
    """{topic: path} of every bench_<topic>.py here."""
    return {p.stem[len("bench_"):]: p for p in sorted(HERE.glob("bench_*.py"))}


def _load(path):
    spec = importlib.util.spec_from_file_location(f"bench_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run(only=None):
    """{"machine": ..., "results": {topic: {name: number}}, "errors": {topic: message}}."""
    results, errors = {}, {}
    for topic, path in discover().items():
        if only and topic not in only:
            continue
        print(f"running bench_{topic} ...", file=sys.stderr, flush=True)
        try:
            results[topic] = {k: float(v) for k, v in _load(path).measure().items()}
        except Exception as exc:  # one broken benchmark must not stop the rest
            errors[topic] = f"{type(exc).__name__}: {exc}"
    return {"machine": machine_info(), "results": results, "errors": errors}


def table(report):
    """The figures as an aligned text table (benchmark, figure, value)."""
    rows = [("benchmark", "figure", "value")]
    for topic, figures in report["results"].items():
        rows += [(topic, name, f"{value:,.6g}") for name, value in figures.items()]
    rows += [(topic, "error", message) for topic, message in report["errors"].items()]
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    m = report["machine"]
    head = f"{m['cpu']}, {m['cores']} cores, {m['os']}, Python {m['python']}, {m['date']}"
    return head + "\n" + "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip()
                                   for r in rows)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", metavar="TOPIC", help="run these topics only")
    parser.add_argument("--out", default=str(HERE.parent / "out" / "bench" / "results.json"),
                        metavar="PATH")
    args = parser.parse_args(argv)
    unknown = set(args.only or ()) - set(discover())
    if unknown:
        parser.error(f"--only: no bench_{sorted(unknown)[0]}.py; have {', '.join(discover())}")
    report = run(args.only)
    print(table(report))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    tmp = f"{args.out}.part"
    with open(tmp, "w") as fh:
        json.dump(report, fh, indent=1)
        fh.write("\n")
    os.replace(tmp, args.out)
    return 1 if report["errors"] else 0


if __name__ == "__main__":
    sys.exit(main())
