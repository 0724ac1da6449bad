"""numba for rpmap's kernel modules, started without importing all of ``scipy.linalg``.

The first kernel a process compiles or loads from numba's cache initialises numba's CPU target,
whose array-math module checks that a BLAS is there by importing ``scipy.linalg.cython_blas``;
that imports the package ``scipy.linalg`` first, ~0.2-0.3 s of a map command's start-up (more
than loading all of its kernels). rpmap's kernels call no BLAS. Here the extension module
``scipy.linalg.cython_blas`` is loaded by itself (a few ms) and registered under its name, so
numba finds it imported and goes on; ``import scipy.linalg`` later loads the package as usual and
finds the same module. Where anything differs (no scipy, another layout, scipy.linalg already
imported) nothing is done and numba imports scipy.linalg itself.

The kernel modules import ``njit`` from here.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import sys


def _load_cython_blas() -> None:
    name = "scipy.linalg.cython_blas"
    if name in sys.modules or "scipy.linalg" in sys.modules:
        return
    try:
        scipy = importlib.util.find_spec("scipy")
        if scipy is None or scipy.origin is None:
            return
        folder = os.path.join(os.path.dirname(scipy.origin), "linalg")
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            path = os.path.join(folder, "cython_blas" + suffix)
            if os.path.exists(path):
                spec = importlib.util.spec_from_file_location(name, path)
                if spec is None or spec.loader is None:
                    return
                module = importlib.util.module_from_spec(spec)
                sys.modules[name] = module
                spec.loader.exec_module(module)
                return
    except Exception:  # numba imports scipy.linalg as it always does
        sys.modules.pop(name, None)


_load_cython_blas()

from numba import njit  # noqa: E402

__all__ = ["njit"]
