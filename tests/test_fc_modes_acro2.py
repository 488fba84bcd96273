"""FLIP and GUIDED_NOGPS flown closed loop on the real Simulation (truth = the plant's state).

Reference (ArduCopter 4.5.7 SITL binary, thesis_f450.json frame, ALT_HOLD at 15 m, sticks centred
by RC override, FLIP): a right roll flip of 353 deg (ATTITUDE rollspeed integrated at 50 Hz) in
1.12 s, back in ALT_HOLD, 15.0 -> 13.4 m at its end and 10.6 m once ALT_HOLD stopped the sink.
Here the same flip takes 1.12 s too; the sink is larger (about 2.5 m in the flip, 6 m after).
"""

from __future__ import annotations

import math

import pytest

from flight_helpers import boot, hover_in, truth
from mavlink_defs import modes as M
from quad_sitl.fc.control_math import q_from_euler
from quad_sitl.loop import Simulation


def flip(pitch_pwm=1500, roll_pwm=1500):
    """ALT_HOLD at 15 m, FLIP with the sticks as given (centred again after entry); the body
    rotation integrated from the plant's rates while in FLIP, and what happened after."""
    s, _ = hover_in("ALT_HOLD", 15.0)
    fc = s.fc
    s.set_rc(1, roll_pwm)
    s.set_rc(2, pitch_pwm)
    s.run_for(0.05)
    assert s.set_mode("FLIP") == (True, "")
    s.set_rc(1, 1500)
    s.set_rc(2, 1500)
    rot = [0.0, 0.0]
    t0 = s.time_s
    while fc.mode_num == M.FLIP and s.time_s - t0 < 3.0:
        snap = s.plant.snap
        rot[0] += snap.p * 0.0025
        rot[1] += snap.q * 0.0025
        s.run_for(0.0025)
    took = s.time_s - t0
    back = (fc.mode_num, fc.mode_reason)
    s.run_for(5.0)
    r, p, _ = s.plant.euler()
    return [math.degrees(a) for a in rot], took, back, truth(s)[2], (math.degrees(r), math.degrees(p)), s


def test_flip_roll_right_completes_360_and_returns():
    (roll_deg, pitch_deg), took, back, alt, (r, p), _ = flip()
    print(f"FIG flip roll: {roll_deg:.0f} deg in {took:.2f} s, altitude after {alt:.1f} m (from 15)")
    assert 350.0 <= roll_deg <= 375.0 and abs(pitch_deg) < 30.0
    assert took < 2.5 and back == (M.ALT_HOLD, M.MODE_REASONS["flip_complete"]) == (M.ALT_HOLD, 13)
    assert abs(r) < 5.0 and abs(p) < 5.0 and alt > 3.0


def test_flip_pitch_back_and_roll_left():
    (roll_deg, pitch_deg), took, back, *_ = flip(pitch_pwm=1900)
    assert 350.0 <= pitch_deg <= 375.0 and back[0] == M.ALT_HOLD and took < 2.5
    (roll_deg, pitch_deg), *_ = flip(roll_pwm=1300)            # roll stick left (< 40 deg)
    assert -375.0 <= roll_deg <= -350.0


def test_flip_refusals():
    s, _ = boot()
    text = "Mode change to FLIP failed: init failed"
    assert s.set_mode("FLIP") == (False, text)                 # disarmed (as the 4.5.7 binary)
    s, _ = hover_in("LOITER", 5.0)
    assert s.set_mode("FLIP") == (False, text)                 # only from ACRO/STABILIZE/ALT_HOLD


def test_guided_nogps_flies_attitude_targets_without_gps():
    s = Simulation(seed=7)
    s.params.set("SIM_GPS_DISABLE", 1)
    s.run_for(3.0)
    fc = s.fc
    assert not fc.est.gps_ok
    assert s.set_mode("GUIDED") == (False, "Mode change to GUIDED failed: requires position") or not fc.armed
    assert s.set_mode("GUIDED_NOGPS") == (True, "")
    assert s.arm() == (True, "")
    g = fc.mode
    # climb at 1 m/s level for 5 s, then hold 10 deg roll right for 2 s with zero climb
    for _ in range(50):
        assert g.set_angle(fc, q_from_euler(0.0, 0.0, 0.0), (0, 0, 0), 100.0, False)
        s.run_for(0.1)
    up = truth(s)[2]
    assert 3.0 < up < 6.0, up
    rolls = []
    for _ in range(20):
        g.set_angle(fc, q_from_euler(math.radians(10.0), 0.0, 0.0), (0, 0, 0), 0.0, False)
        s.run_for(0.1)
        rolls.append(math.degrees(s.plant.euler()[0]))
    # (without GPS the estimate's roll creeps toward level in a sustained lean: the truth drifts up)
    assert all(abs(r - 10.0) < 2.0 for r in rolls[5:]), rolls
    assert truth(s)[4] > 0.5                                   # rolled right: moving east
    # no new target for 3 s: level again, holding height
    # (the truth may stay tilted a while: the GPS-less estimate lost part of the 10 deg lean)
    s.run_for(4.0)
    assert fc.mode.ang_att[:2] == (0.0, 0.0) and abs(math.degrees(fc.est.roll)) < 2.0
    assert abs(truth(s)[2] - up) < 1.5
    assert fc.mode_num == M.GUIDED_NOGPS
