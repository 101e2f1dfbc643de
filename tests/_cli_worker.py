"""One ``etpc`` process for many commands, with its address space capped and an alarm each.

Used by the fuzz and limits tests: starting an interpreter per command would cost more than
the commands. :func:`start` returns ``run(argv, cwd) -> {"rc", "err", "out", "rss"}`` (rss:
the worker's peak resident memory so far, bytes) and a ``stop``; a
command that leaks past the cap gets a MemoryError (reported as ``rc = "traceback"``), one that
hangs a TimeoutError, and a worker that dies outright fails the test that ran it.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

DRIVER = r"""
import contextlib, io, json, os, resource, signal, sys, traceback
resource.setrlimit(resource.RLIMIT_AS, (int(sys.argv[1]),) * 2)
from etpc.cli import main
def alarm(signum, frame):
    raise TimeoutError("command took longer than the alarm")
signal.signal(signal.SIGALRM, alarm)
for line in sys.stdin:
    req = json.loads(line)
    os.chdir(req["cwd"])
    out, err = io.StringIO(), io.StringIO()
    signal.alarm(int(sys.argv[2]))
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main(req["argv"])
    except BaseException:
        rc = "traceback"
        err.write(traceback.format_exc())
    finally:
        signal.alarm(0)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(json.dumps({"rc": rc, "err": err.getvalue(), "out": out.getvalue(), "rss": rss}),
          flush=True)
"""


def start(memory, alarm):
    """Start a worker capped at ``memory`` bytes of address space, ``alarm`` s per command."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    proc = subprocess.Popen([sys.executable, "-c", DRIVER, str(int(memory)), str(int(alarm))],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)

    def run(argv, cwd):
        proc.stdin.write(json.dumps({"argv": list(argv), "cwd": str(cwd)}) + "\n")
        proc.stdin.flush()
        line = proc.stdout.readline()
        assert line, f"the worker died (memory cap or crash) on {argv}"
        return json.loads(line)

    def stop():
        proc.stdin.close()
        proc.wait(timeout=60)
    return run, stop
