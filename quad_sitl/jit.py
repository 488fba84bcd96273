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


def kernel(fn):
    """``fn`` compiled with numba (nopython, cached), or ``fn`` itself without numba."""
    if numba is None:
        return fn
    path = fn.__code__.co_filename
    stamp = _stamp(path)
    if _stamps.get(path) != stamp:
        fresh = _read_stamps() or {}         # other processes may have added files meanwhile
        fresh.update(_stamps)
        fresh[path] = stamp
        _stamps.update(fresh)
        _write_stamps(_stamps)
    dispatcher = numba.njit(cache=True)(fn)
    KERNELS.append(dispatcher)
    return dispatcher


# (mode, throttle us, seconds): on the ground, then airborne (the navigation modes only run
# their controllers in the air)
WARM_UP_FLIGHT = (("STABILIZE", 1000, 0.3), ("ACRO", 1000, 0.3), ("ALT_HOLD", 1800, 1.5),
                  ("ALT_HOLD", 1500, 0.3), ("LOITER", 1500, 0.5), ("GUIDED", 1500, 0.5),
                  ("RTL", 1500, 0.5), ("LAND", 1500, 0.5))


def warm_up() -> float:
    """Fly a short throwaway flight through the modes so that every per-tick kernel is
    compiled (cold cache) or loaded (warm cache) now. A paced run with ground stations then
    pays a first-run compile (about 17 s here) up front instead of as a stall at the first
    arm. Returns the wall seconds it took: under a second with a warm cache, mostly loading
    the cached kernels, which the run would load anyway."""
    if numba is None:
        return 0.0
    import time

    from quad_sitl.loop import Simulation

    t0 = time.perf_counter()
    sim = Simulation(seed=0)
    try:
        sim.run_for(3.0)                      # boot: gyro calibration, GPS fix
        for mode, throttle_us, seconds in WARM_UP_FLIGHT:
            sim.set_mode(mode)
            if not sim.fc.armed:
                sim.arm(force=True)
            sim.rc_channels[2] = throttle_us
            sim.run_for(seconds)
        sim.plant.step(sim.physics_dt_s)      # the per-substep path of plants with Python-only effects
    finally:
        sim.close()
    return time.perf_counter() - t0
