"""The default vehicle (what `run` and `fly` fly) has drag, so it has a top speed.

Full throttle and full forward pitch in STABILIZE (ANGLE_MAX 30 deg): thrust 4 k_T omega_max^2
= 24.5 N, 12.2 N of it forward; rotor drag k_d sum(omega) = 2.3e-4 x 2160 = 0.50 N/(m/s) plus
parasitic 0.02 v^2 balance it at 15.2 m/s. Without drag it passed 300 m/s in 30 s.
"""

from __future__ import annotations

import math

import pytest

from quad_sitl.loop import Simulation


def test_full_throttle_stabilize_top_speed_is_a_quadcopters():
    sim = Simulation(seed=1)
    assert {"rotor_drag", "parasitic_drag"} <= {e.name for e in sim.plant.effects}
    sim.run_for(3.0)
    assert sim.arm()[0]
    sim.set_rc(3, 1700)
    sim.run_for(4.0)
    sim.set_rc(2, 1000)                 # full forward pitch
    sim.set_rc(3, 2000)                 # full throttle
    top = 0.0
    end = sim.time_us + 25_000_000
    while sim.time_us < end:
        sim.tick()
        top = max(top, math.hypot(sim.plant.snap.vn, sim.plant.snap.ve))
    sim.close()
    assert top == pytest.approx(15.2, abs=1.0)          # 15.25 m/s measured, climbing ~11 m/s
