"""Ahead-of-time compiled entry points of the loop, loaded without importing numba.

An :class:`Entry` stands for one compiled function that Python calls (``etpc.kernel``'s
``run_linear``; an upper layer declares its own). Called, it runs the function from an extension
module that numba's ``pycc`` built for exactly these argument types, so a warm process pays
for neither numba's import nor its dispatcher (about 1 s of a 2 s ``etpc simulate``).

* **Where.** ``<cache_dir()>/aot/<name>-<digest>/`` (:func:`etpc._jit.cache_dir`: a folder the
  user can write, not site-packages), holding the module and the SHA-256 of its bytes.
* **Key.** ``digest`` hashes the sources of the compiled code (the entry's ``sources``), the
  numba, llvmlite and Python versions, numba's code-generation settings (``NUMBA_OPT``,
  ``NUMBA_CPU_NAME``, ``NUMBA_CPU_FEATURES``), the CPU (the code is built for the host's) and the
  argument types (:func:`type_key`: dtype, ndim, layout and writability of each array, the
  class and fields of each named tuple, the type of each scalar), all read without numba.
  Editing a kernel, upgrading numba or passing other types selects another folder; stale
  folders are never used again and the whole ``aot`` folder may be deleted at any time.
* **Built** on the first call with a new key, in this process (:mod:`etpc._aot_build`), in a
  temporary folder renamed into place (a file lock keeps concurrent processes from building
  the same module twice); pycc's C helpers are compiled once into ``aot/helpers-<digest>/``.
* **Falls back** to the JIT dispatcher (same rules, same arithmetic: the results are bit for
  bit those of the AOT code) when ``ETPC_AOT=0``, when an argument has no key, or when the
  module cannot be built (no C compiler...; recorded in ``<folder>.failed`` so later runs do
  not retry until the key changes). A module that fails its checksum or does not import is
  removed and rebuilt.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import platform
import shutil
import sys
import tempfile
from collections.abc import Callable
from typing import Any

import numpy as np

from ._jit import cache_dir

__all__ = ["Entry", "enabled", "aot_dir", "type_key"]

#: How every entry is compiled: hashed into every key besides the entry's own sources.
BUILD_SOURCES = ("etpc._jit", "etpc._aot_build")
#: The loop's rules and their named tuples, for the entries that call them.
KERNEL_SOURCES = ("etpc.kernel", "etpc.kernel_types")


def enabled() -> bool:
    """False when ``$ETPC_AOT`` is ``0``: every entry then runs its JIT dispatcher."""
    return os.environ.get("ETPC_AOT", "1").strip() != "0"


def aot_dir() -> str:
    """The folder of the ahead-of-time compiled modules (under :func:`etpc._jit.cache_dir`)."""
    return os.path.join(cache_dir(), "aot")


def type_key(value: object) -> str | None:
    """A string naming the numba type ``value`` would get, computed without numba; None for
    a value this module does not handle (the JIT dispatcher then runs).

    Examples
    --------
    >>> type_key(np.zeros((2, 3)))
    '<f8:2C:w'
    >>> type_key((1, 2.0, True))
    '(int,float,bool)'
    """
    if isinstance(value, np.ndarray):
        flags = value.flags
        layout = "C" if flags.c_contiguous else ("F" if flags.f_contiguous else "A")
        return (f"{value.dtype.str}:{value.ndim}{layout}:{'w' if flags.writeable else 'r'}"
                f"{'' if flags.aligned else 'u'}")
    if isinstance(value, tuple):
        parts = [type_key(v) for v in value]
        if None in parts:
            return None
        cls = type(value)
        if cls is not tuple and not hasattr(cls, "_fields"):
            return None  # a tuple subclass numba would not type as a named tuple
        name = "" if cls is tuple else f"{cls.__module__}.{cls.__qualname__}{cls._fields}"
        return f"{name}({','.join(parts)})"
    if type(value) in (bool, int, float, np.float64, np.int64, np.bool_):
        if type(value) is int and not -2**63 <= value < 2**63:
            return None
        return type(value).__name__
    return None


def _file_digest(path: str) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def _cpu() -> str:
    """What identifies the host's instruction set (the modules are built for it)."""
    lines = []
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:  # the first processor's lines are enough
                if line.startswith(("model name", "flags")):
                    lines.append(line)
                if len(lines) == 2:
                    break
    except OSError:
        pass
    return platform.machine() + "".join(lines)


_ENV_DIGEST: list[str] = []


def _version_file(package: str) -> str:
    """The digest of a package's ``_version.py`` (or ``__init__.py``), found without importing
    it (reading distribution metadata would cost more)."""
    origin = importlib.util.find_spec(package).origin
    version = os.path.join(os.path.dirname(origin), "_version.py")
    return _file_digest(version if os.path.exists(version) else origin)


def _environment() -> str:
    """Versions and CPU the compiled code depends on (computed once per process)."""
    if not _ENV_DIGEST:
        versions = [_version_file(p) for p in ("numba", "llvmlite")]
        codegen = [os.environ.get(f"NUMBA_{v}") for v in ("OPT", "CPU_NAME", "CPU_FEATURES")]
        _ENV_DIGEST.append(f"{versions}{np.__version__}{sys.version}"
                           f"{sys.implementation.cache_tag}{_cpu()}{codegen}")
    return _ENV_DIGEST[0]


class Entry:
    """A compiled function called from Python, served ahead-of-time compiled when possible.

    Parameters
    ----------
    module, name : str
        Where the numba dispatcher lives (imported only for the JIT path or a build).
    sources : tuple of str
        Modules whose source files the compiled code depends on (hashed into the key, with
        ``module`` and :data:`BUILD_SOURCES`); the loop's entries name
        :data:`KERNEL_SOURCES`.

    Notes
    -----
    The function must return nothing (results go into its array arguments).
    """

    def __init__(self, module: str, name: str, sources: tuple[str, ...] = ()) -> None:
        self.module, self.name = module, name
        self.sources = tuple(dict.fromkeys((module, *sources, *BUILD_SOURCES)))
        self._source_digest: str | None = None
        self._by_key: dict = {}
        self._last: tuple | None = None  # (arguments, function) of the last call

    def __repr__(self) -> str:
        return f"Entry({self.module}.{self.name})"

    def __call__(self, *args: Any) -> None:
        last = self._last
        if last is not None and len(args) == len(last[0]) and all(
                a is b or (type(a) is type(b) and type(a) in (int, float, bool))
                for a, b in zip(args, last[0], strict=True)):
            return last[1](*args)
        fn = self.function(args)
        self._last = (args, fn)
        return fn(*args)

    def jit(self) -> Callable[..., None]:
        """The numba dispatcher (imports numba)."""
        return getattr(importlib.import_module(self.module), self.name)

    def function(self, args: tuple) -> Callable[..., None]:
        """What runs for these arguments: the AOT function, built if need be, else the JIT
        dispatcher."""
        key = type_key(args) if enabled() else None
        if key is None:
            return self.jit()
        if key not in self._by_key:
            self._by_key[key] = self._aot(key, args) or self.jit()
        return self._by_key[key]

    def folder(self, key: str) -> str:
        """The folder of the module for the argument types ``key``."""
        if self._source_digest is None:
            files = [importlib.util.find_spec(m).origin for m in self.sources]
            self._source_digest = "".join(_file_digest(f) for f in files)
        text = f"{self._source_digest}|{_environment()}|{self.name}|{key}"
        digest = hashlib.sha256(text.encode()).hexdigest()[:20]
        return os.path.join(aot_dir(), f"{self.name}-{digest}")

    def _aot(self, key: str, args: tuple):
        folder = self.folder(key)
        fn = _load(folder, self.name)
        if fn is not None or os.path.exists(folder + ".failed"):
            return fn
        try:
            os.makedirs(aot_dir(), exist_ok=True)
            with _Lock(folder + ".lock"):
                fn = _load(folder, self.name)  # another process may have built it meanwhile
                if fn is None and not os.path.exists(folder + ".failed"):
                    _build(self, folder, args)
                    fn = _load(folder, self.name)
                    if fn is None and not os.path.exists(folder + ".failed"):
                        _failed(folder, "the module built does not import")
        except OSError:  # a cache folder we cannot write: the JIT dispatcher serves
            return None
        return fn


def _module_name(folder: str) -> str:
    """The extension's name: the entry's, the same for every key (pycc's C helpers, compiled
    once, carry it); folders tell the modules apart."""
    return "_etpc_aot_" + os.path.basename(folder).rsplit("-", 1)[0]


def _load(folder: str, name: str):
    """The function ``name`` of the module in ``folder``, or None (a bad module is removed)."""
    if not os.path.isdir(folder):
        return None
    modname = _module_name(folder)
    loaded = sys.modules.get(modname)
    if loaded is not None and os.path.dirname(loaded.__file__) == folder:
        return getattr(loaded, name)
    try:
        with open(os.path.join(folder, "sha256")) as f:
            expected = f.read().strip()
        files = [f for f in os.listdir(folder) if f.startswith(modname + ".")]
        path = os.path.join(folder, files[0])
        if _file_digest(path) != expected:
            raise ImportError(f"{path}: checksum mismatch")
        spec = importlib.util.spec_from_file_location(modname, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        fn = getattr(module, name)
    except Exception:  # corrupt, partial or foreign: remove it, a build replaces it
        _remove(folder)
        return None
    sys.modules[modname] = module
    return fn


def _remove(folder: str) -> None:
    try:  # renamed first, so that no other process loads it half deleted
        trash = tempfile.mkdtemp(dir=os.path.dirname(folder), prefix=".trash-")
        os.replace(folder, os.path.join(trash, "x"))
        shutil.rmtree(trash, ignore_errors=True)
    except OSError:
        pass


def _build(entry: Entry, folder: str, args: tuple) -> None:
    parent = os.path.dirname(folder)
    tmp = tempfile.mkdtemp(dir=parent, prefix=".build-")
    try:
        from . import _aot_build
        path = _aot_build.build(entry.module, entry.name, args, tmp, _module_name(folder))
        with open(os.path.join(tmp, "sha256"), "w") as f:
            f.write(_file_digest(path))
        os.replace(tmp, folder)
    except Exception as exc:  # no compiler, pycc gone...: the JIT dispatcher serves
        _failed(folder, f"{type(exc).__name__}: {exc}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _failed(folder: str, why: str) -> None:
    """Record that the module of ``folder`` cannot be had (later runs take the JIT at once)."""
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(folder), prefix=".failed-")
    with os.fdopen(fd, "w") as f:
        f.write(why + "\n")
    os.replace(tmp, folder + ".failed")
    name = os.path.basename(folder).rsplit("-", 1)[0]
    print(f"etpc: could not compile {name} ahead of time ({why}); using numba's JIT "
          f"(see {folder}.failed)", file=sys.stderr)


class _Lock:
    """An exclusive lock on a file (POSIX ``flock``; no lock where there is none)."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __enter__(self):
        self.file = open(self.path, "a")
        try:
            import fcntl
            fcntl.flock(self.file, fcntl.LOCK_EX)
        except ImportError:
            pass
        return self

    def __exit__(self, *exc):
        self.file.close()  # releases the lock


#: :func:`etpc.kernel.run_linear`, the linear loop of ``etpc simulate`` and the batched sweeps.
run_linear = Entry("etpc.kernel", "run_linear", sources=KERNEL_SOURCES)
