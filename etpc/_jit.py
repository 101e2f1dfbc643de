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

import os

__all__ = ["jit", "inner", "cache_dir", "kernel"]


def cache_dir() -> str:
    """The folder numba caches compiled etpc code in."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "etpc", "numba")


# Set when etpc is imported (etpc/__init__.py imports this module), so before any numba import.
os.environ.setdefault("NUMBA_CACHE_DIR", cache_dir())


def _numba():
    import numba
    return numba


def jit(fn, **options):
    """``numba.njit`` with the on-disk cache: the decorator of every compiled rule.

    Compiled without numba's reference counting (``_nrt=False``): the rules only index arrays
    they are given (no allocation, no array returned), and reference counting the arrays of
    the state tuples cost about half of each sample. ``forceinline`` lets LLVM inline every
    rule into its caller: the rules take the state tuples by value, and copying them into
    each call cost half of what was left (Example 2, batch 1000: 1070 -> 480 ns per sample).
    ``error_model="numpy"`` drops the ZeroDivisionError branch of every ring index ``k % n``
    (each n is at least 1 by construction). Neither changes a result: both were checked
    bit-identical on ``etpc simulate`` and ``etpc testbed``.
    """
    return _numba().njit(cache=True, _nrt=False, forceinline=True, error_model="numpy",
                         **options)(fn)


def inner(fn):
    """Like :func:`jit`, for functions only compiled code calls (no Python wrapper to build)."""
    return jit(fn, no_cpython_wrapper=True)


class _Lazy:
    """A module imported on first attribute access: importing etpc (or building the CLI
    parser) does not import numba (and with it scipy); the first run does."""

    def __init__(self, name):
        self._name = name

    def __getattr__(self, attr):
        import importlib
        return getattr(importlib.import_module(self._name), attr)


kernel = _Lazy("etpc.kernel")
