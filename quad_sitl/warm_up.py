"""Compile (cold cache) or load every per-tick kernel before a run starts its clock.

``quad-sitl run`` calls ``warm_up`` first, so a first run's compile is paid up front instead of
as a stall at the first arm that a ground station would see. (``fly`` does not: in lockstep a
kernel compiled at its first call costs only wall time, and a flight compiles only what it
calls.) On a
cold cache it flies a short throwaway flight through the modes, which compiles every kernel
the tick calls, and records the signatures (``jit.mark_cache_complete``); with that record it
only loads them from the cache (``jit.load_cached``), flying nothing. It flies the simulation,
so it lives beside loop.py, not in ``quad_sitl.jit`` (which imports nothing of the simulation).
"""

from __future__ import annotations

import importlib
import tempfile
import time

from quad_sitl import jit

# (mode, throttle us, seconds): on the ground, then airborne (the navigation modes only run
# their controllers in the air)
WARM_UP_FLIGHT = (("STABILIZE", 1000, 0.3), ("ACRO", 1000, 0.3), ("ALT_HOLD", 1800, 1.5),
                  ("ALT_HOLD", 1500, 0.3), ("LOITER", 1500, 0.5), ("GUIDED", 1500, 0.5),
                  ("RTL", 1500, 0.5), ("LAND", 1500, 0.5))


def warm_up(fly: bool = False) -> float:
    """Make every per-tick kernel ready in this process: load them from a complete cache, or
    else fly a short throwaway flight through the modes that compiles them (about 26 CPU s here
    on a first run), so a paced run pays that up front instead of as a stall at the first arm.
    ``fly`` flies even with a complete cache (the test of what the flight compiles). Returns
    the wall seconds it took."""
    if not jit.available():
        return 0.0
    t0 = time.perf_counter()
    if not fly and jit.cache_complete():
        for module in jit.cached_kernel_modules():
            importlib.import_module(module)
        jit.load_cached()
        return time.perf_counter() - t0
    from quad_sitl.logs.flight_logger import FlightLogger
    from quad_sitl.loop import Simulation
    from quad_sitl.params.store import ParamStore
    from quad_sitl.sim import imu_jit
    from quad_sitl.vehicle import load_vehicle

    jit.set_up_compiler()
    log_dir = tempfile.TemporaryDirectory(prefix="quad_sitl_warm_up_")
    params, vehicle = ParamStore(), load_vehicle(None)
    # with a logger: run logs at 400 Hz, and its records are packed by a kernel
    sim = Simulation(vehicle, params, seed=0, logger=FlightLogger(log_dir.name, params, vehicle))
    try:
        sim.run_for(3.0)                      # boot: gyro calibration, GPS fix
        for mode, throttle_us, seconds in WARM_UP_FLIGHT:
            sim.set_mode(mode)
            if not sim.fc.armed:
                sim.arm(force=True)
            sim.rc_channels[2] = throttle_us
            sim.run_for(seconds)
        sim.plant.step(sim.physics_dt_s)      # the per-substep path of plants with Python-only effects
        imu_jit.notch_update(imu_jit.new_state(), 0.0, 0.0, 0.0, 0.0, 0)   # the gyro notch (INS_HNTCH_ENABLE)
    finally:
        sim.close()
        log_dir.cleanup()
    jit.mark_cache_complete()
    return time.perf_counter() - t0
