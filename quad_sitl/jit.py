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


KERNELS: list = []        # every compiled kernel's dispatcher (warm-up coverage is tested)


def kernel(fn):
    """``fn`` compiled with numba (nopython, cached), or ``fn`` itself without numba."""
    if numba is None:
        return fn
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
