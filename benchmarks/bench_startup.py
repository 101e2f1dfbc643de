"""Compile latency: ``etpc simulate example2 --json`` (60 s) as a whole process, cache empty.

Figures (wall seconds, best of ``repeats`` cold caches; each child starts with an empty
``$XDG_CACHE_HOME``, so numba's JIT cache and the ahead-of-time modules are both cold):

* ``first_s``: the first run after an install: numba compiles the loop's rules and pycc the
  module of its entry (etpc/_aot.py), which the run then uses; target <= 10 s.
* ``later_s``: a run once the module is there (numba is not imported); target <= 0.5 s.
* ``first_jit_s`` / ``later_jit_s``: the same with ``ETPC_AOT=0`` (numba's JIT and its
  cache, what a machine without a C compiler gets).

The children keep their bytecode in ``out/bench/pycache`` (an installed package has its .pyc
files). Results go to ``out/bench/startup.json`` (untracked). The machine's load changes these
figures a lot: read them as "measured under load" unless the load average printed is near 0.
Run: ``python benchmarks/bench_startup.py [--repeats N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "out" / "bench"
CMD = [sys.executable, "-m", "etpc", "simulate", "example2", "--json"]
TARGETS = {"first_s": "<= 10", "later_s": "<= 0.5"}


def _env(cache: str, **extra: str) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONDONTWRITEBYTECODE", "NUMBA_CACHE_DIR", "ETPC_AOT")}
    return {**env, "PYTHONPYCACHEPREFIX": str(OUT / "pycache"), "XDG_CACHE_HOME": cache,
            **extra}


def _run(env: dict) -> float:
    start = time.perf_counter()
    subprocess.run(CMD, check=True, capture_output=True, env=env)
    return time.perf_counter() - start


def measure(repeats: int = 2) -> dict:
    """Return the figures as a dict (name -> number)."""
    OUT.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as warm:
        _run(_env(warm))  # writes the children's .pyc files
    figures: dict = {}
    for _ in range(repeats):
        for suffix, extra in (("", {}), ("_jit", {"ETPC_AOT": "0"})):
            with tempfile.TemporaryDirectory() as cache:
                first = _run(_env(cache, **extra))
                later = min(_run(_env(cache, **extra)) for _ in range(3))
            for name, value in ((f"first{suffix}_s", first), (f"later{suffix}_s", later)):
                figures[name] = min(value, figures.get(name, value))
    return figures


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=2, help="cold caches per figure")
    args = parser.parse_args(argv)
    figures = measure(args.repeats)
    load = os.getloadavg()[0]
    for key, value in figures.items():
        target = f"(target {TARGETS[key]})" if key in TARGETS else ""
        print(f"{key:14s} {value:>8.2f}  {target}")
    print(f"load average (1 min) at the end: {load:.2f}")
    path = OUT / "startup.json"
    path.write_text(json.dumps({"figures": figures, "repeats": args.repeats,
                                "load_average_1min": load}, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
