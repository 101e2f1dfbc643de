"""The layers: dependencies point one way, the module graph has no import cycle, the core runs
without MuJoCo, cvxpy and Dask, and a command of a missing extra says what to install.

The graph is read from the source (every ``import``, ``from ... import``, and
``importlib.import_module``/``__import__`` call with a string literal, at any depth), with the
installed names: ``etpc/`` is ``etpc``, ``design/`` is ``etpc.design``, ``testbed/`` is
``etpc.testbed``.
"""

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent
FOLDERS = {"etpc": "etpc", "design": "etpc.design", "testbed": "etpc.testbed"}
UPPER = ("etpc.design", "etpc.testbed")
HEAVY = ("mujoco", "cvxpy", "dask", "distributed")
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))


def _modules():
    """{module name: (path, is_package)} of every source module."""
    out = {}
    for folder, package in FOLDERS.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = path.relative_to(ROOT / folder).with_suffix("")
            parts = [] if rel.parts == ("__init__",) else list(rel.parts)
            is_pkg = parts[-1:] == ["__init__"] or not parts
            if parts[-1:] == ["__init__"]:
                parts = parts[:-1]
            out[".".join([package, *parts])] = (path, is_pkg)
    return out


MODULES = _modules()


def _resolve(name, module, is_pkg, level):
    if level == 0:
        return name
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    base = base[:len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _target(name):
    """The module an imported name lives in: the longest known prefix, else the name."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        if ".".join(parts[:i]) in MODULES:
            return ".".join(parts[:i])
    return name


def _imports(module):
    """[(imported module, at_import_time)] of one module; at_import_time is False inside a
    function (the import runs only when the function is called) or under TYPE_CHECKING."""
    path, is_pkg = MODULES[module]
    tree = ast.parse(path.read_text(), str(path))
    found = []

    def visit(node, top):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            top = False
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            top = False
        if isinstance(node, ast.Import):
            found.extend((_target(a.name), top) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(node.module or "", module, is_pkg, node.level)
            for alias in node.names:
                full = f"{base}.{alias.name}"
                found.append((_target(full) if full in MODULES else _target(base), top))
        elif isinstance(node, ast.Call):
            func = ast.unparse(node.func)
            if func in ("importlib.import_module", "import_module", "__import__") and node.args:
                arg = node.args[0]
                if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                    found.append((_target(arg.value), top))
        for child in ast.iter_child_nodes(node):
            visit(child, top)

    visit(tree, True)
    return found


def _layer(module):
    for upper in UPPER:
        if module == upper or module.startswith(upper + "."):
            return upper
    return "etpc.io" if module.startswith("etpc.io") else "core"


def test_the_graph_sees_function_level_and_importlib_imports():
    """The walker itself: a function-level import and an importlib call are edges."""
    assert ("etpc.io.run_options", False) in _imports("etpc.cli")
    assert any(t == "mujoco" and not top for t, top in _imports("etpc.testbed.model"))
    assert ("etpc.scenario", True) in _imports("etpc.design.schema")


def test_no_upward_edge():
    bad = []
    for module in MODULES:
        layer = _layer(module)
        if layer in UPPER:
            continue
        for target, top in _imports(module):
            if _layer(target) in UPPER:
                bad.append(f"{module} -> {target}")
            if top and target.split(".")[0] in HEAVY:
                bad.append(f"{module} -> {target} at import time")
    assert not bad, bad


def test_design_never_imports_mujoco_and_testbed_never_cvxpy_at_import_time():
    bad = [f"{m} -> {t}" for m in MODULES for t, top in _imports(m) if top and (
        _layer(m) == "etpc.design" and t.split(".")[0] in ("mujoco",)
        or _layer(m) == "etpc.testbed" and t.split(".")[0] in ("cvxpy",))]
    assert not bad, bad


def test_no_cycle_among_import_time_edges():
    graph = {m: sorted({t for t, top in _imports(m) if top and t in MODULES and t != m})
             for m in MODULES}
    state, stack, cycles = {}, [], []

    def dfs(node):
        state[node] = "open"
        stack.append(node)
        for nxt in graph[node]:
            if state.get(nxt) == "open":
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                dfs(nxt)
        stack.pop()
        state[node] = "done"

    for module in graph:
        if module not in state:
            dfs(module)
    assert not cycles, [" -> ".join(c) for c in cycles]


def test_core_simulation_imports_no_heavy_package():
    code = ("import sys, etpc; r = etpc.simulate(etpc.Scenario.load('example2', "
            "{'run.duration': 1.0})); import etpc.cli; etpc.cli.build_parser(); "
            "print(sorted({m.split('.')[0] for m in sys.modules} & set(" + repr(HEAVY) + ")))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


BLOCKER = textwrap.dedent("""
    import importlib.abc, importlib.metadata as md, sys
    GONE = set(sys.argv[1].split(","))
    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in GONE:
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    sys.meta_path.insert(0, Block())
    real = md.distribution
    def distribution(name):
        if name.replace("-", "_") in GONE:
            raise md.PackageNotFoundError(name)
        return real(name)
    md.distribution = distribution
    from etpc.cli import main
    sys.exit(main(sys.argv[2:]))
""")


@pytest.mark.parametrize("gone, argv, extra", [
    ("cvxpy,clarabel,cvxopt", ["design", "analyze", "example2"], "design"),
    ("mujoco", ["testbed", "experiment1", "--set", "run.duration=0.1"], "testbed"),
    ("dask,distributed", ["sweep", "example2", "--grid", "trigger.sigma_u=0.1", "--seeds", "1",
                          "--out", "{tmp}/sweep"], "scale"),
])
def test_a_command_of_a_missing_extra_says_what_to_install(gone, argv, extra, tmp_path):
    argv = [a.format(tmp=tmp_path) for a in argv]
    out = subprocess.run([sys.executable, "-c", BLOCKER, gone, *argv], capture_output=True,
                         text=True, env=ENV, cwd=tmp_path)
    assert out.returncode == 2, out.stderr[-500:]
    assert out.stderr.startswith(f"etpc: error: etpc {argv[0]} needs the {extra} extra: pip "
                                 f"install 'etpc[{extra}]' (no module named "
                                 f"{gone.split(',')[0]!r})")
    assert out.stderr.count("\n") == 1


def test_a_missing_module_that_is_no_extra_is_not_hidden():
    """With the extra installed, a ModuleNotFoundError is a bug: it keeps its traceback."""
    from etpc import plugins
    assert plugins.missing_extra("design", ModuleNotFoundError("x", name="cvxpy")) is None \
        or not plugins.extra_installed("design")
    assert plugins.missing_extra("simulate", ModuleNotFoundError("x", name="cvxpy")) is None
