"""Building one ahead-of-time compiled entry point with numba's ``pycc`` (see :mod:`etpc._aot`).

Imported only to build: it imports numba. The module exports the numba dispatcher's Python
function under its own name, typed for the arguments of the first call, compiled for the host
CPU without numba's reference counting (like :func:`etpc._jit.jit`), so that the JIT path and
the AOT path run the same LLVM code on the same machine.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import shutil
import sys
import tempfile
import threading
import warnings

__all__ = ["build"]


def build(module: str, name: str, args: tuple, out_dir: str, module_name: str) -> str:
    """Compile ``module.name`` for the types of ``args`` into the extension ``module_name`` in
    ``out_dir``; returns the path of the extension file.

    ``name`` must be a numba dispatcher returning nothing. Raises whatever numba or the C
    compiler raise.
    """
    import numba
    from numba.core import types
    from numba.core.errors import NumbaPendingDeprecationWarning
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaPendingDeprecationWarning)
        from numba.pycc import CC

    class ParallelCC(CC):
        """pycc, taking its C helpers from the cache, or compiling them on a thread while LLVM
        compiles the kernel (the C compiler runs in a subprocess and LLVM releases the GIL: on
        2 cores the helpers cost no wall time)."""

        def compile(self):
            box = {}

            def helpers():
                try:
                    box["objects"] = _helper_objects(self, CC, os.path.dirname(out_dir))
                except BaseException as exc:  # re-raised in the main thread
                    box["error"] = exc
            self._helpers = threading.Thread(target=helpers, daemon=True)
            self._helpers.start()
            self._box = box
            try:
                super().compile()
            finally:
                self._helpers.join()

        def _get_extra_cflags(self):
            # The helpers only box and unbox the arguments of one call: optimising them
            # harder, or keeping debug information, would double the C compiler's time.
            return super()._get_extra_cflags() + (["-O1", "-g0"] if os.name == "posix" else [])

        def _compile_mixins(self, build_dir):
            self._helpers.join()
            if "error" in self._box:
                raise self._box["error"]
            return self._box["objects"]

    dispatcher = getattr(importlib.import_module(module), name)
    cc = ParallelCC(module_name)
    cc.output_dir = out_dir
    cc.use_nrt = False
    cc.target_cpu = "host"
    cc.export(name, types.void(*[numba.typeof(a) for a in args]))(dispatcher.py_func)
    cc.compile()
    return os.path.join(out_dir, cc.output_file)


def _helper_objects(cc, base, cache: str) -> list[str]:
    """pycc's C helpers (its module template and numba's helper library, the same for every
    kernel) as object files, compiled once per numba, Python and compiler flags into
    ``cache/helpers-<digest>/`` and reused by every later build."""
    sources = cc._get_mixin_sources()
    text = repr((sources, cc._get_mixin_defines(), cc._get_extra_cflags(), sys.version,
                 os.environ.get("CC"), os.environ.get("CFLAGS")))
    digest = hashlib.sha256(text.encode())
    for path in sources:
        with open(path, "rb") as f:
            digest.update(f.read())
    folder = os.path.join(cache, f"helpers-{digest.hexdigest()[:20]}")
    listing = os.path.join(folder, "objects")
    if not os.path.exists(listing):
        tmp = tempfile.mkdtemp(dir=cache, prefix=".helpers-")
        try:
            objects = base._compile_mixins(cc, tmp)
            with open(os.path.join(tmp, "objects"), "w") as f:
                f.write("\n".join(os.path.relpath(o, tmp) for o in objects))
            try:
                os.replace(tmp, folder)
            except OSError:  # another process put them there first
                if not os.path.exists(listing):
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    with open(listing) as f:
        objects = [os.path.join(folder, name) for name in f.read().split("\n")]
    if not all(os.path.exists(o) for o in objects):
        raise OSError(f"{folder}: object files missing (delete the folder)")
    return objects
