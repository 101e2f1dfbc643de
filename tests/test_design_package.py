"""Package hygiene: doctests of every design module, light imports for the CLI and schema."""

import doctest
import importlib
import os
import subprocess
import sys

import pytest

MODULES = ["etpc.design.hinf", "etpc.design.interconnection", "etpc.design.lmi",
           "etpc.design.theorem1", "etpc.design.gains", "etpc.design.signals", "etpc.design.ccl"]


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    result = doctest.testmod(importlib.import_module(name))
    assert result.failed == 0


def test_cli_and_schema_do_not_import_cvxpy():
    code = ("import sys, etpc.cli, etpc.scenario as s; s.load_scenario('example1'); "
            "etpc.cli.build_parser(); import etpc.design.cli, etpc.design.schema; "
            "print(any(m.split('.')[0] in ('cvxpy', 'clarabel', 'cvxopt', 'scs') "
            "for m in sys.modules))")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True)
    assert out.stdout.strip() == "False"
