"""Numba set-up of the compiled loop: a user-writable cache, chosen before numba is imported.

Compiled code lives in :func:`cache_dir`: ``$NUMBA_CACHE_DIR`` when the user set it, else
``$XDG_CACHE_HOME/etpc/numba`` (``~/.cache/etpc/numba``), since an installed package may not be
able to write next to its sources. Two kinds are kept there:

* numba's JIT cache (``cache=True``) of every function decorated with :func:`jit`/:func:`inner`,
  keyed by numba itself (source file, its timestamp, argument types);
* in ``aot/``, the ahead-of-time compiled entry points (:mod:`etpc._aot`), one folder per module,
  named by a hash of the kernel sources, numba/llvmlite/numpy/Python versions, CPU and argument
  types, holding the extension and its checksum. A warm run loads one of those without numba.

Only the first run after an install (or after a kernel edit) pays for compilation; either kind
may be deleted at any time (a stale entry is never used again, a bad one is rebuilt).
"""

from __future__ import annotations

import functools
import os
import types
from collections.abc import Callable
from typing import Any

__all__ = ["jit", "inner", "cache_dir", "kernel", "Rule"]


def cache_dir() -> str:
    """The folder numba caches compiled etpc code in."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "etpc", "numba")


# Set when etpc is imported (etpc/__init__.py imports this module), so before any numba import.
os.environ.setdefault("NUMBA_CACHE_DIR", cache_dir())

#: The options of every compiled rule (see :func:`jit`).
OPTIONS = {"cache": True, "_nrt": False, "forceinline": True, "error_model": "numpy",
           "no_cfunc_wrapper": True}


def _numba():
    import numba
    return numba


class Rule:
    """A compiled rule, as compiled code and Python both call it.

    Compiled callers link :attr:`compiled`, built without the wrapper that boxes and unboxes
    Python arguments (``no_cpython_wrapper``): inside the loop the rules only call each other,
    and those wrappers (code for every array of every named tuple argument, compiled and
    optimised with each rule) cost about 2 s of the first run's 11-12 s
    (``benchmarks/bench_startup.py``). A call from Python goes to a second dispatcher of the
    same function, compiled when Python first calls it. Both compile the same source with the
    same options, so they give the same numbers. The wrapper-less one compiles a copy named
    ``<name>.compiled``: numba's cache does not key on options, and under the plain name it
    would hand a dispatcher that needs the Python wrapper (an older etpc's, sharing the cache)
    code without one.
    """

    def __init__(self, fn: Callable[..., Any], options: dict) -> None:
        numba = _numba()
        functools.update_wrapper(self, fn)
        self.py_func = fn
        twin = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__,
                                  fn.__closure__)
        twin.__qualname__ = f"{fn.__qualname__}.compiled"
        self.compiled = numba.njit(no_cpython_wrapper=True, **options)(twin)
        self._python = numba.njit(**options)(fn)

    def __call__(self, *args: Any) -> Any:
        return self._python(*args)

    def __repr__(self) -> str:
        return f"Rule({self.__module__}.{self.__qualname__})"


_TYPED: list[bool] = []


def _register_type() -> None:
    """Tell numba that a :class:`Rule` named in compiled code is its :attr:`Rule.compiled`."""
    if not _TYPED:
        from numba.core import types as nbtypes
        from numba.extending import typeof_impl

        @typeof_impl.register(Rule)
        def _typeof_rule(value, context):
            return nbtypes.Dispatcher(value.compiled)
        _TYPED.append(True)


def jit(fn: Callable[..., Any], **options: Any) -> Rule:
    """A compiled rule (:class:`Rule`) with the on-disk cache: the decorator of every rule.

    Compiled without numba's reference counting (``_nrt=False``): the rules only index arrays
    they are given (no allocation, no array returned), and reference counting the arrays of
    the state tuples cost about half of each sample. ``forceinline`` lets LLVM inline every
    rule into its caller: the rules take the state tuples by value, and copying them into
    each call cost half of what was left (Example 2, batch 1000: 1070 -> 480 ns per sample).
    ``error_model="numpy"`` drops the ZeroDivisionError branch of every ring index ``k % n``
    (each n is at least 1 by construction). Neither changes a result: both were checked
    bit-identical on ``etpc simulate`` and ``etpc testbed``. No rule is called through a C
    function pointer, so none gets numba's C wrapper (``no_cfunc_wrapper``).
    """
    _register_type()
    return Rule(fn, {**OPTIONS, **options})


def inner(fn: Callable[..., Any]) -> Any:
    """Like :func:`jit`, for functions only compiled code calls: the numba dispatcher alone,
    without a Python wrapper."""
    return _numba().njit(no_cpython_wrapper=True, **OPTIONS)(fn)


class _Lazy:
    """A module imported on first attribute access: importing etpc (or building the CLI
    parser) does not import numba (and with it scipy); the first run does."""

    def __init__(self, name):
        self._name = name

    def __getattr__(self, attr):
        import importlib
        return getattr(importlib.import_module(self._name), attr)


kernel = _Lazy("etpc.kernel")
