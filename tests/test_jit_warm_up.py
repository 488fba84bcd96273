"""quad_sitl.warm_up compiles (or loads) every per-tick kernel before a paced run, so a
ground station never sees a first-run compile stall in flight."""

from __future__ import annotations

import pytest

from quad_sitl import jit
from quad_sitl.warm_up import warm_up
from quad_sitl.loop import Simulation

pytestmark = pytest.mark.skipif(not jit.available(), reason="numba not available")


def _compiled():
    return {id(k): len(k.signatures) for k in jit.KERNELS}


def test_after_warm_up_a_flight_through_the_modes_compiles_nothing_new():
    took = warm_up()
    assert took > 0.0
    before = _compiled()
    assert sum(1 for n in before.values() if n > 0) >= 15      # the hot path's kernels are ready
    sim = Simulation(seed=3)
    sim.run_for(3.0)
    assert sim.set_mode("ALT_HOLD")[0] and sim.arm()[0]
    sim.rc_channels[2] = 1800
    sim.run_for(3.0)
    sim.rc_channels[2] = 1500
    for mode in ("LOITER", "STABILIZE", "ACRO", "ALT_HOLD", "GUIDED", "RTL", "LAND"):
        sim.set_mode(mode)
        sim.rc_channels[0] = 1600
        sim.run_for(0.5)
        sim.rc_channels[0] = 1500
    sim.run_for(8.0)
    sim.close()
    after = _compiled()
    grew = [k.py_func.__qualname__ for k in jit.KERNELS if after[id(k)] != before[id(k)]]
    assert grew == [], f"compiled in flight after the warm-up: {grew}"
