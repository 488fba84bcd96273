"""Compile (cold cache) or load every per-tick kernel before a paced run starts its clock.

``quad-sitl run`` and ``fly`` call ``warm_up`` first, so a first run's compile is paid up
front instead of as a stall at the first arm. It flies the simulation, so it lives beside
loop.py, not in ``quad_sitl.jit`` (which imports nothing of the simulation).
"""

from __future__ import annotations

import time

from quad_sitl import jit
from quad_sitl.loop import Simulation
from quad_sitl.sim import imu_jit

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
    if not jit.available():
        return 0.0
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
        imu_jit.notch_update(imu_jit.new_state(), 0.0, 0.0, 0.0, 0.0, 0)   # the gyro notch (INS_HNTCH_ENABLE)
    finally:
        sim.close()
    return time.perf_counter() - t0
