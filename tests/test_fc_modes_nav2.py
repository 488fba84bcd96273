"""CIRCLE and POSHOLD flown closed loop on the real Simulation (truth = the plant's state).

Reference (ArduCopter 4.5.7 SITL binary, thesis_f450.json frame, CIRCLE entered at 15 m with
sticks centred by RC override): radius 9.64 m mean (9.26..10.05), 18.02 s a turn.
Reference figures from the defaults: CIRCLE_RADIUS 10 m, CIRCLE_RATE 20 deg/s (18 s a turn; the
AC_Circle speed limit sqrt(0.5 WPNAV_ACCEL r) = 3.54 m/s does not bind at 10 m), PHLD_BRAKE_RATE
8 deg/s, PHLD_BRAKE_ANGLE 30 deg.
"""

from __future__ import annotations

import math

import pytest

from flight_helpers import hover_in, truth, unwrap
from mavlink_defs import modes as M
from quad_sitl.fc.modes import poshold as P


def fly_circle(s, seconds):
    fc = s.fc
    cn, ce = (c * 0.01 for c in fc.modes[M.CIRCLE].center)
    rows = []
    for _ in range(int(seconds / 0.1)):
        s.run_for(0.1)
        n, e, up, _, _ = truth(s)
        to_centre = math.atan2(ce - e, cn - n)
        rows.append((s.time_s, math.hypot(n - cn, e - ce), math.atan2(e - ce, n - cn), up,
                     math.degrees((fc.est.yaw - to_centre + math.pi) % (2 * math.pi) - math.pi)))
    return (cn, ce), rows


def test_circle_radius_period_and_yaw():
    s, _ = hover_in("CIRCLE")
    n0, e0, _, _, _ = truth(s)
    yaw0 = s.fc.est.yaw
    (cn, ce), rows = fly_circle(s, 45.0)
    # the centre is CIRCLE_RADIUS ahead of where the mode started
    assert math.hypot(cn - (n0 + 10 * math.cos(yaw0)), ce - (e0 + 10 * math.sin(yaw0))) < 1.0   # (estimate vs truth)
    steady = rows[len(rows) // 4:]
    radii = [r for _, r, _, _, _ in steady]
    ang = unwrap([a for _, _, a, _, _ in steady])
    rate = (ang[-1] - ang[0]) / (steady[-1][0] - steady[0][0])
    mean_r = sum(radii) / len(radii)
    print(f"FIG circle: radius mean {mean_r:.2f} m ({min(radii):.2f}..{max(radii):.2f}), "
          f"period {2 * math.pi / rate:.2f} s")
    assert abs(mean_r - 10.0) < 0.3 and 9.0 < min(radii) and max(radii) < 11.0
    assert 2 * math.pi / rate == pytest.approx(18.0, abs=0.4)          # clockwise (rate > 0)
    assert all(abs(y) < 10.0 for *_, y in steady)                      # facing the centre
    assert all(abs(up - 10.0) < 0.5 for _, _, _, up, _ in steady)


def test_circle_speed_limit_and_counter_clockwise():
    """CIRCLE_RATE -30 deg/s on 5 m: the speed limit sqrt(0.5 x 250 x 500) = 250 cm/s caps the
    rate at 0.5 rad/s (28.6 deg/s): 12.6 s a turn, counter-clockwise."""
    s, _ = hover_in("CIRCLE", CIRCLE_RADIUS=500, CIRCLE_RATE=-30)
    _, rows = fly_circle(s, 30.0)
    steady = rows[len(rows) // 3:]
    ang = unwrap([a for _, _, a, _, _ in steady])
    rate = (ang[-1] - ang[0]) / (steady[-1][0] - steady[0][0])
    assert rate < 0.0 and 2 * math.pi / -rate == pytest.approx(4 * math.pi, abs=0.4)
    assert all(abs(r - 5.0) < 0.8 for _, r, _, _, _ in steady)


def poshold_stop(brake_rate):
    """Pitch stick 1300 us for 2 s (about 4 m/s), released: distance and time to stop."""
    s, _ = hover_in("POSHOLD", PHLD_BRAKE_RATE=brake_rate)
    ph = s.fc.modes[M.POSHOLD]
    s.run_for(3.0)
    assert (ph.roll_axis.mode, ph.pitch_axis.mode) == (P.LOITER, P.LOITER)
    s.set_rc(2, 1300)
    s.run_for(2.0)
    n0, _, _, v0, _ = truth(s)
    assert ph.pitch_axis.mode == P.PILOT_OVERRIDE and v0 > 3.5
    s.set_rc(2, 1500)
    t0, seen, max_brake = s.time_s, [], 0.0
    while s.time_s - t0 < 20.0 and ph.pitch_axis.mode != P.LOITER:
        s.run_for(0.05)
        seen.append(ph.pitch_axis.mode)
        max_brake = max(max_brake, math.degrees(s.plant.euler()[1]))
    n1, e1, _, v1, _ = truth(s)
    stop = (n1 - n0, s.time_s - t0, v0, max_brake)
    s.run_for(5.0)                                   # LOITER holds where it stopped
    n2, e2, _, _, _ = truth(s)
    return stop, seen, math.hypot(n2 - n1, e2 - e1)


def test_poshold_pilot_lean_brake_then_loiter():
    (dist8, t8, v0, brake8), seen, drift = poshold_stop(8)
    (dist12, t12, _, brake12), _, _ = poshold_stop(12)
    print(f"FIG poshold from {v0:.1f} m/s: PHLD_BRAKE_RATE 8: {dist8:.1f} m in {t8:.1f} s (brake pitch "
          f"{brake8:.1f} deg); 12: {dist12:.1f} m in {t12:.1f} s")
    order = [m for i, m in enumerate(seen) if i == 0 or seen[i - 1] != m]
    canon = [P.PILOT_OVERRIDE, P.BRAKE, P.BRAKE_READY_TO_LOITER, P.BRAKE_TO_LOITER, P.LOITER]
    assert order == sorted(order, key=canon.index) and order[-1] == P.LOITER     # in that order
    assert {P.PILOT_OVERRIDE, P.BRAKE, P.BRAKE_TO_LOITER} <= set(order)
    # (the 4.5.7 binary, same stick, with its frame model's drag: 4.4 m/s, stopped in 8.1 m / 3.0 s)
    assert 8.0 < dist8 < 18.0 and t8 < 7.0                   # (t: until the axis is in LOITER)
    assert dist12 < dist8 - 1.5 and t12 < t8                 # a faster brake stops sooner
    assert brake8 <= 30.5 and brake12 <= 30.5                # PHLD_BRAKE_ANGLE
    assert drift < 1.0


def body_vel(s):
    """(forward, right) m/s, heading rad, altitude m of the plant."""
    _, _, up, vn, ve = truth(s)
    y = s.plant.euler()[2]
    return vn * math.cos(y) + ve * math.sin(y), -vn * math.sin(y) + ve * math.cos(y), y, up


def test_drift_throttle_assist():
    from quad_sitl.fc.modes.drift import throttle_assist
    assert throttle_assist(100.0, 0.5) == pytest.approx(0.5 - 0.18)          # full gain at mid stick
    assert throttle_assist(-500.0, 0.5) == pytest.approx(0.8)                # capped at +0.3
    assert throttle_assist(100.0, 0.8) == 0.8                                # outside 0.213..0.787


def test_drift_turns_with_the_roll_stick_and_brakes():
    s, _ = hover_in("DRIFT")
    s.run_for(2.0)
    assert math.hypot(*body_vel(s)[:2]) < 0.3
    s.set_rc(2, 1300)                                   # pitch forward: accelerate
    s.run_for(3.0)
    fwd, right, _, _ = body_vel(s)
    assert fwd > 5.0 and abs(right) < 0.5
    s.set_rc(1, 1700)                                   # roll stick right: a right turn
    yaws = []
    for _ in range(40):
        s.run_for(0.1)
        yaws.append(body_vel(s)[2])
    ang = unwrap(yaws)
    rate = math.degrees(ang[-1] - ang[10]) / 3.0
    # stick 1700 us = 1421 cdeg (of ANGLE_MAX 30 deg) x 202.5/45 = 64 deg/s, less 7-14 % at 3.5-7 m/s
    # (the 4.5.7 binary turned 46.4 deg/s: its RC1 spans 1000..2000 us, so 1700 is 1125 cdeg there,
    # and the same formula gives 46.8 deg/s at its 3.8 m/s)
    print(f"FIG drift: turn {rate:.1f} deg/s at roll stick 1700 us")
    assert 50.0 < rate < 66.0
    s.set_rc(1, 1500)
    s.set_rc(2, 1500)                                   # released: the pitch brake stops it
    t0 = s.time_s
    while s.time_s - t0 < 10.0 and math.hypot(*body_vel(s)[:2]) > 0.3:
        s.run_for(0.1)
    assert s.time_s - t0 < 6.0 and s.fc.mode_num == M.DRIFT
