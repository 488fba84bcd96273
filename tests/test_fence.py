"""The geofence (quad_sitl/fc/fence.py) flown closed loop on the real Simulation.

Reference behaviour measured on the ArduCopter 4.5.7 SITL binary (instance 2, GUIDED velocity
3 m/s north into FENCE_RADIUS 50, AVOID_ENABLE default): breach at 50.0 m -> RTL, STATUSTEXT
severity 5 "Fence Breached", FENCE_STATUS (1, 1, BOUNDARY, t), SYS_STATUS GEOFENCE unhealthy;
the breach cleared 10 s later (the manual recovery a mode change starts). A polygon not containing
home: "PreArm: vehicle outside fence" while disarmed; FENCE_TYPE 0 with FENCE_ENABLE 1:
"PreArm: Fences enabled, but none selected". The ceiling with FENCE_ACTION 4: BRAKE at 15.0 m.
"""

from __future__ import annotations

import math

import pytest

from mavlink_defs import modes as M
from quad_sitl.fc import fence as F
from flight_helpers import boot, horizontal, takeoff
from quad_sitl.loop import Simulation

DEG_PER_M = 1.0 / 111319.49   # the estimator's DEG_PER_M_LAT, close enough for fence vertices


def fly_velocity(s, vn, vd, seconds, each):
    """GUIDED velocity (resent as a GCS would) for ``seconds``; ``each(s)`` every 0.05 s."""
    for _ in range(int(seconds / 0.05)):
        if s.fc.mode_num == M.GUIDED:
            s.fc.guided_velocity_ned(vn, 0.0, vd)
        s.run_for(0.05)
        each(s)


def test_circle_fence_breach_rtl_recovery_and_return():
    s, rec = boot(FENCE_ENABLE=1, FENCE_RADIUS=50)
    fc, fence = s.fc, s.fc.fence
    takeoff(s)
    seen = {"peak": 0.0, "breach_r": None, "breach_t": None, "clear_t": None, "unhealthy": False}

    def watch(sim):
        r = horizontal(sim)
        seen["peak"] = max(seen["peak"], r)
        if fence.breaches and seen["breach_t"] is None:
            seen["breach_r"], seen["breach_t"] = r, sim.time_s
            seen["unhealthy"] = fence.sys_status() == (True, True, False)
            seen["type"] = fence.mavlink_breach_type()
        if seen["breach_t"] is not None and not fence.breaches and seen["clear_t"] is None:
            seen["clear_t"] = sim.time_s

    fly_velocity(s, 3.0, 0.0, 40.0, watch)
    assert fc.mode_num == M.RTL and fc.mode_reason == M.MODE_REASONS["fence_breach"] == 10
    # breached on the 50 m line (25 Hz check at 3 m/s: <= 0.12 m late, plus the estimate's error)
    assert 49.5 <= seen["breach_r"] <= 51.0, seen
    assert seen["peak"] < 55.0, seen                   # RTL stops it within a braking distance
    assert seen["unhealthy"] and seen["type"] == F.BREACH_BOUNDARY
    assert fence.breach_count == 1 and fence.breach_time_ms == pytest.approx(seen["breach_t"] * 1000, abs=60)
    # the mode change started the 10 s manual recovery: the breach stays flagged that long
    assert 9.99 <= seen["clear_t"] - seen["breach_t"] <= 10.2, seen
    texts = [(sev, text) for _, sev, text in rec.messages if "Fence" in text]
    assert texts == [(5, "Fence Breached")]
    fence_err = [(sub, code) for _, sub, code in rec.errors if sub == 9]
    assert fence_err == [(9, F.TYPE_CIRCLE), (9, 0)]
    # RTL brings it home and lands
    assert s.run_until(lambda sim: not sim.fc.armed, 80.0)
    assert horizontal(s) < 2.0 and fence.breach_count == 1 and fence.sys_status() == (True, True, True)


def test_backup_fence_rebreach_report_only_and_clear():
    """FENCE_ACTION 0: no mode change, so no recovery pause; 20 m past the first breach the
    backup fence is a new breach; back inside it clears at once."""
    s, rec = boot(FENCE_ENABLE=1, FENCE_RADIUS=30, FENCE_ACTION=0)
    fence = s.fc.fence
    takeoff(s, 8.0)
    at = []

    def watch(sim):
        if fence.breach_count > len(at):
            at.append(horizontal(sim))

    fly_velocity(s, 4.0, 0.0, 20.0, watch)
    assert s.fc.mode_num == M.GUIDED
    assert len(at) == 3, at                                          # 30 m, then every 20 m further
    assert all(lim - 0.5 <= r <= lim + 1.0 for r, lim in zip(at, (30.0, 50.0, 70.0))), at
    assert [t for _, _, t in rec.messages].count("Fence Breached") == 3
    fly_velocity(s, -5.0, 0.0, 16.0, lambda sim: None)
    assert horizontal(s) < 29.0 and fence.breaches == 0 and fence.breach_count == 3


def test_ceiling_breach_brake_action():
    s, rec = boot(FENCE_ENABLE=1, FENCE_ALT_MAX=15, FENCE_ACTION=4)
    fence = s.fc.fence
    takeoff(s, 10.0)
    top = [0.0]
    fly_velocity(s, 0.0, -1.0, 12.0, lambda sim: top.__setitem__(0, max(top[0], -sim.plant.body.state[2])))
    assert s.fc.mode_num == M.BRAKE and fence.mavlink_breach_type() == F.BREACH_MAXALT
    assert 15.0 <= top[0] <= 17.0, top     # BRAKE's climb-rate-0 shaping stops 1 m/s within ~1.5 m
    assert (5, "Fence Breached") in [(sev, t) for _, sev, t in rec.messages]


def square(half_m, centre_n=0.0, command=F.CMD_POLY_INCLUSION, home=(0.0, 0.0)):
    lat0, lon0 = home
    k = math.cos(math.radians(lat0))
    pts = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
    return [dict(command=command, param1=4, x=int(round((lat0 + (centre_n + a * half_m) * DEG_PER_M) * 1e7)),
                 y=int(round((lon0 + b * half_m * DEG_PER_M / k) * 1e7))) for a, b in pts]


def test_polygon_inclusion_and_exclusion_prearm_and_breach():
    s, _ = boot(FENCE_ENABLE=1, FENCE_TYPE=4)
    fc, fence = s.fc, s.fc.fence
    home = (fc.est.home_lat_deg, fc.est.home_lon_deg)
    assert fc.arm(method="mavlink") == (False, "PreArm: Fences enabled, but none selected")
    fence.set_items(square(50.0, centre_n=150.0, home=home))      # inclusion zone 100..200 m north
    s.run_for(0.1)
    assert fence.breaches == F.TYPE_POLYGON and fence.breach_count == 1     # checked while disarmed
    assert fence.sys_status() == (True, True, False)
    assert s.set_mode("LOITER")[0]
    assert fc.arm(method="mavlink") == (False, "PreArm: vehicle outside fence")
    # home inside the inclusion square, an exclusion square 20..40 m north
    fence.set_items(square(60.0, home=home) + square(10.0, centre_n=30.0, command=F.CMD_POLY_EXCLUSION, home=home))
    s.run_for(0.1)
    assert fence.breaches == F.TYPE_POLYGON         # the mode change above began a 10 s recovery
    s.run_for(10.0)
    assert fence.breaches == 0 and fc.arm(method="mavlink") == (True, "")
    hn, he, _ = fc.home_ned()
    assert fence.polygon_breached(fc, hn + 30.0, he) and not fence.polygon_breached(fc, hn + 50.0, he)
    assert fence.polygon_breached(fc, hn + 70.0, he)
    assert not fence.within(fc, hn + 30.0, he, 10.0) and fence.within(fc, hn + 10.0, he, 10.0)


def test_fence_needs_position_and_enable_command():
    s = Simulation(seed=5)
    s.params.set("FENCE_ENABLE", 1)
    s.params.set("SIM_GPS_DISABLE", 1)
    s.run_for(3.0)
    fc = s.fc
    assert fc.arm(method="mavlink") == (False, "PreArm: Fence enabled, need position estimate")
    assert fc.arm(force=True, method="mavlink") == (False, "PreArm: Fence enabled, need position estimate")
    fc.fence.enable(False)          # DO_FENCE_ENABLE 0: FENCE_ENABLE itself is left as it is
    assert s.params.get("FENCE_ENABLE") == 1 and fc.fence.sys_status() == (True, False, True)
    assert fc.arm(method="mavlink") == (True, "")


def test_guided_destination_outside_fence_refused_and_smart_rtl_action():
    s, rec = boot(FENCE_ENABLE=1, FENCE_RADIUS=40, FENCE_ACTION=5)
    fc = s.fc
    takeoff(s)
    hn, he, _ = fc.home_ned()
    assert fc.guided_goto_ned(hn + 60.0, he, -10.0) == (False, "destination refused")   # outside 40 m
    s.run_for(0.01)
    assert (22, 5) in [(sub, code) for _, sub, code in rec.errors]                      # NAVIGATION
    assert fc.guided_goto_ned(hn + 30.0, he, -10.0) == (True, "")
    assert fc.guided_goto_ned(hn + 20.0, he, -150.0)[0] is False                        # above ALT_MAX
    fly_velocity(s, 3.0, 0.0, 20.0, lambda sim: None)
    assert fc.mode_num == M.SMART_RTL and fc.mode_reason == 10      # FENCE_ACTION 5: SmartRTL
