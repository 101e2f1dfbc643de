"""Package hygiene: the design CLI and schema import no solver (doctests of every design
module run in tests/test_doctests.py)."""

import os
import subprocess
import sys


def test_cli_and_schema_do_not_import_cvxpy():
    code = ("import sys, etpc.cli, etpc.scenario as s; s.load_scenario('example1'); "
            "etpc.cli.build_parser(); import etpc.design.cli, etpc.design.schema; "
            "print(any(m.split('.')[0] in ('cvxpy', 'clarabel', 'cvxopt', 'scs') "
            "for m in sys.modules))")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True)
    assert out.stdout.strip() == "False"
