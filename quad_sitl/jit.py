"""One switch for the numba-compiled hot kernels.

A kernel is a plain Python function on floats and float64 arrays, written once; ``kernel``
compiles it with numba (``cache=True``: compiled once per machine, then loaded from
__pycache__). QUAD_SITL_NO_JIT=1, or numba failing to import, leaves every kernel as the
plain Python function, so the same source runs either way (slower without numba).
Compiled kernels use no fastmath: IEEE arithmetic in source order, as CPython does.
"""

from __future__ import annotations

import os

try:
    if os.environ.get("QUAD_SITL_NO_JIT"):
        raise ImportError("disabled by QUAD_SITL_NO_JIT")
    import numba
except ImportError:  # pragma: no cover - exercised with QUAD_SITL_NO_JIT
    numba = None


def available() -> bool:
    return numba is not None


def kernel(fn):
    """``fn`` compiled with numba (nopython, cached), or ``fn`` itself without numba."""
    if numba is None:
        return fn
    return numba.njit(cache=True)(fn)
