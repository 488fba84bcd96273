"""One switch for the numba-compiled hot kernels.

A kernel is a plain Python function on floats and float64 arrays, written once; ``kernel``
compiles it with numba (``cache=True``: compiled once per machine, then loaded from
__pycache__). QUAD_SITL_NO_JIT=1, or numba failing to import, leaves every kernel as the
plain Python function, so the same source runs either way (slower without numba).
Compiled kernels use no fastmath: IEEE arithmetic in source order, as CPython does.

numba's cache notices edits to a kernel's own file only, not to kernels it calls from other
files (an effect's formula compiled into the plant kernel, a helper shared by two kernels).
So the source files of all kernels are stamped in ``__pycache__/kernel_sources.json``; when
any of them changed since, every cached kernel of the package is dropped and recompiled.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

try:
    if os.environ.get("QUAD_SITL_NO_JIT"):
        raise ImportError("disabled by QUAD_SITL_NO_JIT")
    import numba
except ImportError:  # pragma: no cover - exercised with QUAD_SITL_NO_JIT
    numba = None


def available() -> bool:
    return numba is not None


def new_state(n: int):
    """A zeroed kernel state of n floats: a float64 array for the compiled kernels, a list of
    Python floats without numba (so the plain kernels compute with floats, not numpy scalars)."""
    if numba is None:
        return [0.0] * n
    import numpy as np
    return np.zeros(n)


KERNELS: list = []        # every compiled kernel's dispatcher (warm-up coverage is tested)
PACKAGE_DIR = Path(__file__).resolve().parent
STAMP_FILE = PACKAGE_DIR / "__pycache__" / "kernel_sources.json"


def _stamp(path: str) -> list:
    st = os.stat(path)
    return [st.st_mtime_ns, st.st_size]


def _read_stamps() -> dict | None:
    try:
        stamps = json.loads(STAMP_FILE.read_text())
    except (OSError, ValueError):
        return None
    return stamps if isinstance(stamps, dict) else None


def _write_stamps(stamps: dict) -> None:
    tmp = STAMP_FILE.with_name(f"{STAMP_FILE.name}.{os.getpid()}.tmp")
    try:
        STAMP_FILE.parent.mkdir(exist_ok=True)
        tmp.write_text(json.dumps(stamps, sort_keys=True))
        os.replace(tmp, STAMP_FILE)
    except OSError:       # a read-only install: numba caches elsewhere and nobody edits it
        tmp.unlink(missing_ok=True)


def drop_cached_kernels() -> int:
    """Delete every numba cache file of the package; returns how many."""
    n = 0
    for f in PACKAGE_DIR.rglob("__pycache__/*.nb[ic]"):
        try:
            f.unlink()
            n += 1
        except OSError:
            pass
    return n


def _check_stamps() -> dict:
    """The recorded stamps if every kernel source is unchanged; else drop the caches and start over."""
    stamps = _read_stamps()
    if stamps is not None:
        try:
            if all(_stamp(path) == stamp for path, stamp in stamps.items()):
                return stamps
        except OSError:
            pass
    drop_cached_kernels()
    _write_stamps({})
    return {}


_stamps = _check_stamps() if numba is not None else {}


def _stamp_source(fn) -> None:
    path = fn.__code__.co_filename
    stamp = _stamp(path)
    if _stamps.get(path) != stamp:
        fresh = _read_stamps() or {}         # other processes may have added files meanwhile
        fresh.update(_stamps)
        fresh[path] = stamp
        _stamps.update(fresh)
        _write_stamps(_stamps)


def helper(fn):
    """``fn`` itself, which kernels may call as well (numba's register_jitable): a plain
    function for Python callers (floats or arrays), compiled into each kernel that calls it.
    Its file is stamped as a kernel's is, so an edit to it rebuilds those kernels."""
    if numba is None:
        return fn
    _stamp_source(fn)
    from numba.extending import register_jitable
    return register_jitable(fn)


def kernel(fn):
    """``fn`` compiled with numba (nopython, cached), or ``fn`` itself without numba."""
    if numba is None:
        return fn
    _stamp_source(fn)
    dispatcher = numba.njit(cache=True)(fn)
    KERNELS.append(dispatcher)
    return dispatcher
