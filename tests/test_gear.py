"""The landing gear's touchdown pulse (quad_sitl/sim/gear.py): ground contact stops the body
in one step, and the accelerometer must still feel that velocity change, or the estimator
keeps the pre-touchdown velocity on the ground."""

from __future__ import annotations

import math

import pytest

from quad_sitl import jit
from quad_sitl.sim import gear
from quad_sitl.sim.plant import Plant
from quad_sitl.vehicle import load_vehicle

VEHICLE = load_vehicle()
TICK_S = 1.0 / 400.0


def drop(compiled, vn=1.5, ve=-0.5, yaw=0.7, height_m=2.0, seconds=1.5):
    """Motors off, released at height with a horizontal velocity; returns the plant and the
    NED velocity change integrated from the specific force sampled once per 400 Hz tick
    (as the IMU sees it), gravity removed."""
    p = Plant(VEHICLE, compiled=compiled)
    p.set_state(pd=-height_m, vn=vn, ve=ve, yaw=yaw)
    p.set_pwm([1000.0] * 4)
    g = VEHICLE.gravity_m_s2
    dv = [0.0, 0.0, 0.0]
    for _ in range(int(seconds * 400)):
        if compiled is False:
            for _ in range(3):
                p.step(TICK_S / 3)
        else:
            p.advance(TICK_S / 3, 3)
        s, (fx, fy, fz) = p.snap, p.specific_force
        dv[0] += (s.r11 * fx + s.r12 * fy + s.r13 * fz) * TICK_S
        dv[1] += (s.r21 * fx + s.r22 * fy + s.r23 * fz) * TICK_S
        dv[2] += (s.r31 * fx + s.r32 * fy + s.r33 * fz + g) * TICK_S
    return p, dv


@pytest.mark.parametrize("compiled", [False, None], ids=["python", "compiled"])
def test_the_imu_feels_the_velocity_the_ground_took_out(compiled):
    if compiled is None and not jit.available():
        pytest.skip("numba not available")
    p, dv = drop(compiled)
    s = p.snap
    assert s.on_ground and s.vn == s.ve == s.vd == 0.0
    assert p.touchdown_speed_m_s == pytest.approx(math.sqrt(2 * VEHICLE.gravity_m_s2 * 2.0), rel=0.02)
    # start (1.5, -0.5, 0) and end at rest: the IMU-integrated change is (-1.5, +0.5, 0)
    assert dv[0] == pytest.approx(-1.5, abs=0.01)
    assert dv[1] == pytest.approx(0.5, abs=0.01)
    assert abs(dv[2]) < 0.03          # free fall then stop: the pulse cancels the 6.3 m/s fall
    # drained: at rest the accelerometer reads exactly -g again
    assert p.specific_force == (0.0, 0.0, -VEHICLE.gravity_m_s2)


def test_python_and_compiled_paths_agree_bit_for_bit():
    if not jit.available():
        pytest.skip("numba not available")
    a, dva = drop(False, seconds=0.9)
    b, dvb = drop(None, seconds=0.9)
    assert repr(dva) == repr(dvb)
    assert repr(a.specific_force) == repr(b.specific_force)


def test_pulse_spreads_over_the_settle_time_and_sums_to_the_change():
    dt, settle = 1.0 / 1200.0, VEHICLE.gear_settle_s
    a = gear.pulse_alpha(dt, settle)
    left, felt, peak = -2.0, 0.0, 0.0
    t = 0.0
    while left != 0.0 and t < 1.0:
        acc, _, _, left, rest_y, rest_z = gear.drain(left, 0.0, 0.0, a, dt)
        assert rest_y == rest_z == 0.0
        felt += acc * dt
        peak = max(peak, abs(acc))
        t += dt
    assert felt == pytest.approx(-2.0, abs=1e-5)
    assert peak == pytest.approx(2.0 / settle, rel=0.03)   # first step ~ dv / settle
    assert 0.2 < t < 0.5                                   # ~ settle * ln(2e6)


def test_touchdown_dv_is_in_the_level_body_frame():
    bx, by, bz = gear.touchdown_dv(1.0, 0.0, 2.0, math.radians(90.0))   # moving north, nose east
    assert (bx, by, bz) == pytest.approx((0.0, 1.0, -2.0), abs=1e-12)   # north is body left (-y)
