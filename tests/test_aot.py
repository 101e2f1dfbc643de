"""The ahead-of-time compiled loop (etpc._aot): the same figures as numba's JIT bit for bit, no
numba in a warm ``etpc simulate``, and a bad cache never crashes a run."""

import importlib
import os
import subprocess
import sys

import numpy as np
import pytest

from etpc import _aot, _aot_build
from etpc.runner import simulate_scenario
from etpc.scenario import load_scenario

KINDS = ("proposed", "nocomp", "delayfree")
simulate = importlib.import_module("etpc.simulate")  # the module, not etpc.simulate()


def _runs(entry, monkeypatch):
    """Example 2 (20 s, every kind, logs kept) with ``simulate``'s loop served by ``entry``."""
    monkeypatch.setattr(simulate._aot, "run_linear", entry)
    scn = load_scenario("example2", [("run.duration", "20")])
    return {kind: simulate_scenario(scn, kind, keep_log=True) for kind in KINDS}


def _assert_identical(a, b):
    for kind in KINDS:
        assert a[kind].summary == b[kind].summary, kind
        assert a[kind].log.keys() == b[kind].log.keys()
        for name, column in a[kind].log.items():
            np.testing.assert_array_equal(column, b[kind].log[name], err_msg=f"{kind}: {name}")


def _fresh():
    return _aot.Entry("etpc.kernel", "run_linear", sources=_aot.run_linear.sources)


def test_aot_equals_jit_bit_for_bit(monkeypatch):
    aot = _fresh()
    by_aot = _runs(aot, monkeypatch)
    served = list(aot._by_key.values())
    assert served and all(fn is not aot.jit() for fn in served), "the AOT module did not serve"
    monkeypatch.setenv("ETPC_AOT", "0")
    jit = _fresh()
    by_jit = _runs(jit, monkeypatch)
    assert list(jit._by_key.values()) == []  # ETPC_AOT=0: the dispatcher, no key looked up
    _assert_identical(by_aot, by_jit)
    assert by_aot["proposed"].summary["sc_transmissions"] > 0


def test_type_key_tells_layouts_and_scalars_apart():
    a = np.zeros((3, 4))
    keys = {_aot.type_key(x) for x in (a, a.T, a[:, ::2], a.astype(np.int64), np.zeros(3),
                                       1, 1.0, True, np.float64(1.0))}
    assert len(keys) == 9
    readonly = a.copy()
    readonly.flags.writeable = False
    assert _aot.type_key(readonly) != _aot.type_key(a)
    assert _aot.type_key(simulate.Signals) is None and _aot.type_key((1, "x")) is None

    class Pair(tuple):
        pass
    assert _aot.type_key(Pair((1, 2))) is None


def _built_folder(monkeypatch):
    """A folder of the run_linear module built for example 2's types (built if need be)."""
    entry = _fresh()
    _runs(entry, monkeypatch)
    (key,) = entry._by_key
    folder = entry.folder(key)
    assert os.path.isdir(folder)
    return entry, key, folder


@pytest.mark.parametrize("damage", ["truncated", "garbage with its checksum"])
def test_bad_module_is_removed_and_the_run_falls_back(damage, monkeypatch, tmp_path):
    _, key, good = _built_folder(monkeypatch)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))  # cache_dir(): a private copy
    entry = _fresh()
    folder = entry.folder(key)
    os.makedirs(os.path.dirname(folder))
    os.mkdir(folder)
    for name in os.listdir(good):
        with open(os.path.join(good, name), "rb") as f:
            data = f.read()
        if name.endswith(".so"):
            data = data[:len(data) // 2] if damage == "truncated" else b"\x7fELF" + bytes(999)
            so = os.path.join(folder, name)
        with open(os.path.join(folder, name), "wb") as f:
            f.write(data)
    if damage != "truncated":
        with open(os.path.join(folder, "sha256"), "w") as f:
            f.write(_aot._file_digest(so))

    def no_compiler(*args):
        raise RuntimeError("no C compiler here")
    monkeypatch.setattr(_aot_build, "build", no_compiler)
    with_fallback = _runs(entry, monkeypatch)
    assert entry._by_key[key] is entry.jit()
    assert not os.path.exists(folder) and os.path.exists(folder + ".failed")
    monkeypatch.setenv("ETPC_AOT", "0")
    _assert_identical(with_fallback, _runs(_fresh(), monkeypatch))


def test_warm_simulate_does_not_import_numba(monkeypatch):
    _built_folder(monkeypatch)  # the module example 2 needs is in the cache
    code = ("import sys, contextlib, io\n"
            "from etpc.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    main(['simulate', 'example2', '--set', 'run.duration=5', '--json'])\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('numba', 'llvmlite', 'scipy')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={**os.environ, "ETPC_AOT": "1"}).stdout
    assert out.strip() == "[]"


def test_testbed_aot_equals_jit_bit_for_bit(monkeypatch):
    pytest.importorskip("mujoco")
    plant = importlib.import_module("etpc.testbed.plant")
    from etpc.testbed.experiments import simulate_testbed
    scn = load_scenario("experiment1", [("run.duration", "10")])
    runs = []
    for aot in ("1", "0"):
        monkeypatch.setenv("ETPC_AOT", aot)
        entry = _aot.Entry("etpc.testbed.loop", "run_hover", sources=plant._RUN_HOVER.sources)
        monkeypatch.setattr(plant, "_RUN_HOVER", entry)
        runs.append(simulate_testbed(scn, "proposed"))
        assert all(fn is not entry.jit() for fn in entry._by_key.values())
        assert bool(entry._by_key) == (aot == "1")
    by_aot, by_jit = runs
    assert by_aot.summary == by_jit.summary
    assert {"motors", "joints", "y", "u_applied"} <= by_aot.log.keys() == by_jit.log.keys()
    for name, column in by_aot.log.items():
        np.testing.assert_array_equal(column, by_jit.log[name], err_msg=name)


def test_a_build_that_does_not_import_is_not_retried(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))

    def broken_build(module, name, args, out_dir, module_name):
        path = os.path.join(out_dir, module_name + ".so")
        with open(path, "wb") as f:
            f.write(b"not a shared object")
        return path
    monkeypatch.setattr(_aot_build, "build", broken_build)
    entry = _fresh()
    _runs(entry, monkeypatch)
    (key,) = entry._by_key
    assert entry._by_key[key] is entry.jit()
    assert os.path.exists(entry.folder(key) + ".failed")
    assert "does not import" in capsys.readouterr().err
    monkeypatch.setattr(_aot_build, "build", None)  # a second process would not build again
    again = _fresh()
    _runs(again, monkeypatch)
    assert again._by_key[key] is again.jit()


def test_warm_testbed_run_does_not_import_numba(tmp_path):
    pytest.importorskip("mujoco")
    code = ("import sys, contextlib, io\n"
            "from etpc.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    main(['testbed', 'experiment1', '--set', 'controller.kind=proposed',\n"
            "          '--set', 'run.duration=1', '--json', '--quiet'])\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'llvmlite')))\n")
    env = {**os.environ, "ETPC_AOT": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    outs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True, env=env, cwd=tmp_path).stdout for _ in range(2)]
    assert outs[1].strip() == "[]"  # the first run may have built the module, the second not


def test_compiled_callers_see_the_rules_without_python_wrappers():
    """numba types a rule named in compiled code as its wrapper-less dispatcher
    (etpc._jit.Rule); Python's calls go to the twin with the wrapper."""
    import numba

    from etpc import kernel as kn
    for rule in (kn.fires, kn.controller_sample, kn.record_applied, kn.run_linear):
        assert numba.typeof(rule).dispatcher is rule.compiled
        assert rule.compiled.targetoptions["no_cpython_wrapper"]
        assert not rule._python.targetoptions.get("no_cpython_wrapper")
        assert rule.compiled.py_func.__code__ is rule._python.py_func.__code__
    y, held, omega = np.array([1.0, 2.0]), np.array([1.0, 1.5]), np.eye(2)
    assert kn.fires(y, held, omega, 0.01, False) == kn.fires.py_func(y, held, omega, 0.01, False)
