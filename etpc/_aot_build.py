"""Building one ahead-of-time compiled entry point with numba's ``pycc`` (see :mod:`etpc._aot`).

Imported only to build: it imports numba. The module exports the numba dispatcher's Python
function under its own name, typed for the arguments of the first call, compiled for the host
CPU without numba's reference counting (like :func:`etpc._jit.jit`), so that the JIT path and
the AOT path run the same LLVM code on the same machine.
"""

from __future__ import annotations

import importlib
import os
import shutil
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
        """pycc, compiling its C helpers on a thread while LLVM compiles the kernel (the C
        compiler runs in a subprocess and LLVM releases the GIL: on 2 cores the helpers cost
        no wall time)."""

        def compile(self):
            scratch = tempfile.mkdtemp(dir=out_dir, prefix=".mixins-")
            box = {}

            def helpers():
                try:
                    box["objects"] = CC._compile_mixins(self, scratch)
                except BaseException as exc:  # re-raised in the main thread
                    box["error"] = exc
            self._helpers = threading.Thread(target=helpers, daemon=True)
            self._helpers.start()
            self._box = box
            try:
                super().compile()
            finally:
                self._helpers.join()
                shutil.rmtree(scratch, ignore_errors=True)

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
