"""Navigation modes flown closed loop on the real Simulation (plant, sensors with GPS, FC).

GUIDED takeoff / goto / hold / speed change, LOITER hold and full-stick speed, POSHOLD hold,
RTL from 30 m, BRAKE from 5 m/s, home handling, the EKF failsafe and the refusals without
GPS. Checks are on truth (plant state: NED metres from the vehicle home, which is also the
estimator origin) unless they are about the FC's own state. Reference figures (the defaults):
WPNAV_SPEED 10 m/s, WPNAV_ACCEL 2.5 m/s^2, WPNAV_JERK 1 m/s^3, WPNAV_SPEED_UP 2.5 m/s,
WPNAV_ACCEL_Z 1 m/s^2, WPNAV_RADIUS 2 m, LOIT_SPEED 12.5 m/s, RTL_ALT 15 m, RTL_LOIT_TIME 5 s.
"""

from __future__ import annotations

import math

import pytest

from mavlink_defs import modes as M
from quad_sitl.fc.wpnav import SpeedProfile
from quad_sitl.loop import Simulation

THR_MID, THR_HIGH, STICK_LOW = 1500, 1900, 1100
NAV_MODES = (M.GUIDED, M.LOITER, M.RTL, M.BRAKE, M.POSHOLD, M.CIRCLE, M.DRIFT, M.SMART_RTL)


# --- helpers --------------------------------------------------------------------------------------
def boot(seed: int = 11, **params) -> Simulation:
    s = Simulation(seed=seed)
    for k, v in params.items():
        s.params.set(k, v)
    s.run_for(3.0)
    if not params.get("SIM_GPS_DISABLE"):
        assert s.run_until(lambda sim: sim.fc.est.gps_ok, 10.0), "no position estimate"
    return s


def pos(s):
    st = s.plant.body.state
    return st[0], st[1], -st[2]          # north, east, up (m)


def vel(s):
    st = s.plant.body.state
    return st[3], st[4], -st[5]


def hspeed(s) -> float:
    v = vel(s)
    return math.hypot(v[0], v[1])


def watch(s, seconds: float, f, dt: float = 0.05):
    """Run for ``seconds`` and collect f(s) every dt."""
    out = []
    for _ in range(int(round(seconds / dt))):
        s.run_for(dt)
        out.append(f(s))
    return out


def guided_takeoff(s, alt_m: float = 10.0) -> float:
    fc = s.fc
    assert s.set_mode("GUIDED") == (True, "")
    ok, why = s.arm()
    assert ok, why
    t0 = s.time_s
    assert fc.guided_takeoff(alt_m) == (True, "")
    assert s.run_until(lambda sim: fc.mode.takeoff_complete, 30.0), "takeoff did not complete"
    return s.time_s - t0


def fly_to(s, n, e, d, timeout=90.0) -> float:
    fc = s.fc
    assert fc.guided_goto_ned(n, e, d) == (True, "")
    t0 = s.time_s
    assert s.run_until(lambda sim: fc.wpnav.reached_wp_destination(), timeout), "destination not reached"
    return s.time_s - t0


def min_time_jerk_limited(dist: float, v: float, a: float, j: float) -> float:
    """Shortest rest-to-rest time over dist with speed, accel and jerk limits (classic
    7-segment profile), computed independently of quad_sitl.fc.wpnav."""
    def accel_phase(vp):                      # (duration, distance) from rest to vp
        t = 2.0 * math.sqrt(vp / j) if vp * j < a * a else vp / a + a / j
        return t, 0.5 * vp * t
    t_acc, d_acc = accel_phase(v)
    if 2.0 * d_acc <= dist:
        return 2.0 * t_acc + (dist - 2.0 * d_acc) / v
    lo, hi = 0.0, v
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if 2.0 * accel_phase(mid)[1] < dist else (lo, mid)
    return 2.0 * accel_phase(lo)[0]


# --- the speed profile alone ------------------------------------------------------------------------
@pytest.mark.parametrize("length,v,a,j", [(2236.0, 1000.0, 250.0, 100.0), (8000.0, 1000.0, 250.0, 100.0),
                                          (1000.0, 250.0, 100.0, 100.0), (30.0, 1000.0, 250.0, 100.0)])
def test_speed_profile_limits_and_end(length, v, a, j):
    p = SpeedProfile(length, v, a, j)
    assert p.duration == pytest.approx(min_time_jerk_limited(length, v, a, j), rel=1e-6)
    t, prev = 0.0, (0.0, 0.0, 0.0)
    while t < p.duration:
        s_, v_, a_ = p.at(t)
        assert -1e-9 <= v_ <= v + 1e-6 and abs(a_) <= a + 1e-6 and s_ >= prev[0] - 1e-9
        assert abs(a_ - prev[2]) <= j * 0.01 + 1e-6      # jerk limited
        prev, t = (s_, v_, a_), t + 0.01
    assert p.at(p.duration) == (length, 0.0, 0.0)


# --- GUIDED ---------------------------------------------------------------------------------------------
def test_guided_takeoff_goto_hold_and_speed():
    s = boot(seed=11)
    fc = s.fc
    climbs = []
    s.tick_hooks.append(lambda sim: climbs.append(vel(sim)[2]))
    t_climb = guided_takeoff(s, 10.0)
    s.tick_hooks.clear()
    # climb at WPNAV_SPEED_UP: 10 m with 1 m/s^2, 1 m/s^3 is 7.5 s of profile (+ ~1 s ground ramp)
    assert 2.2 <= max(climbs) <= 2.8, f"peak climb {max(climbs):.2f} m/s"
    assert 7.5 <= t_climb <= 11.0, f"takeoff took {t_climb:.1f} s"
    alts = watch(s, 5.0, lambda sim: pos(sim)[2])
    assert max(abs(a - 10.0) for a in alts) < 0.5, f"altitude {min(alts):.2f}..{max(alts):.2f} m"
    assert fc.mode_num == M.GUIDED and not fc.land_complete

    # 22.4 m leg: arrival time within 30 % of the jerk-limited minimum (8.9 s, peak 5 m/s)
    t_ref = min_time_jerk_limited(math.hypot(20.0, 10.0), 10.0, 2.5, 1.0)
    t_leg = fly_to(s, 20.0, 10.0, -10.0)
    n, e, u = pos(s)
    assert math.dist((n, e, u), (20.0, 10.0, 10.0)) <= 2.0          # WPNAV_RADIUS
    assert abs(t_leg - t_ref) <= 0.3 * t_ref, f"leg {t_leg:.1f} s vs {t_ref:.1f} s"
    assert math.degrees(fc.est.yaw) == pytest.approx(math.degrees(math.atan2(10, 20)), abs=5.0)
    err = watch(s, 10.0, lambda sim: math.dist(pos(sim), (20.0, 10.0, 10.0)))
    assert max(err) < 1.0, f"hold error up to {max(err):.2f} m"

    # 80 m leg north: cruise at WPNAV_SPEED; time within 30 % of the 14.5 s minimum
    peak = []
    s.tick_hooks.append(lambda sim: peak.append(hspeed(sim)))
    t_leg = fly_to(s, 100.0, 10.0, -10.0)
    s.tick_hooks.clear()
    t_ref = min_time_jerk_limited(80.0, 10.0, 2.5, 1.0)
    assert abs(t_leg - t_ref) <= 0.3 * t_ref, f"leg {t_leg:.1f} s vs {t_ref:.1f} s"
    assert 9.0 <= max(peak) <= 10.8, f"peak speed {max(peak):.2f} m/s"

    # MAV_CMD_DO_CHANGE_SPEED 4 m/s, then 40 m back south
    assert fc.guided_goto_ned(60.0, 10.0, -10.0) == (True, "")
    assert fc.change_speed(4.0) == (True, "")
    peak.clear()
    s.tick_hooks.append(lambda sim: peak.append(hspeed(sim)))
    assert s.run_until(lambda sim: fc.wpnav.reached_wp_destination(), 40.0)
    s.tick_hooks.clear()
    assert 3.6 <= max(peak) <= 4.5, f"peak speed {max(peak):.2f} m/s at 4 m/s"
    assert math.dist(pos(s), (60.0, 10.0, 10.0)) <= 2.0


def test_guided_global_velocity_and_commands():
    s = boot(seed=12)
    fc = s.fc
    assert fc.guided_takeoff(5.0)[0] is False            # not in GUIDED
    guided_takeoff(s, 8.0)
    assert fc.guided_takeoff(12.0)[0] is False           # already flying
    home = fc.home
    assert home is not None
    # 15 m east, 3 m higher, by latitude/longitude (altitude above home)
    lat, lon = home[0], home[1] + 15.0 / (111319.49 * math.cos(math.radians(home[0])))
    assert fc.guided_goto_global(lat, lon, 11.0, yaw_rad=math.pi) == (True, "")
    assert s.run_until(lambda sim: fc.wpnav.reached_wp_destination(), 40.0)
    s.run_for(3.0)
    n, e, u = pos(s)
    assert abs(n) < 1.0 and abs(e - 15.0) < 1.0 and abs(u - 11.0 - (home[2] - 667.0)) < 0.6
    assert abs(abs(math.degrees(fc.est.yaw)) - 180.0) < 5.0        # explicit yaw kept
    # velocity: 3 m/s west while refreshed, then it stops on the 3 s timeout
    speeds = []
    for _ in range(25):
        assert fc.guided_velocity_ned(0.0, -3.0, 0.0) == (True, "")
        speeds += watch(s, 0.2, lambda sim: vel(sim)[1])
    assert sum(speeds[-20:]) / 20 == pytest.approx(-3.0, abs=0.3)
    s.run_for(9.0)
    assert hspeed(s) < 0.3
    # refused outside GUIDED
    assert s.set_mode("LOITER")[0]
    assert fc.guided_goto_ned(0.0, 0.0, -5.0)[0] is False
    assert fc.guided_velocity_ned(1.0, 0.0, 0.0)[0] is False
    # reposition switches back to GUIDED
    assert fc.reposition_global(home[0], home[1], 8.0) == (True, "")
    assert fc.mode_num == M.GUIDED


# --- home -------------------------------------------------------------------------------------------
def test_home_set_at_arming_and_locking():
    s = boot(seed=13)
    fc = s.fc
    assert fc.home is not None                           # follows the first position fix
    assert fc.set_home(95.0, 0.0, 0.0)[0] is False
    assert fc.set_home(fc.home[0] + 1.0, fc.home[1], 600.0)[0] is False   # 111 km from the origin
    s.run_for(1.0)
    assert s.set_mode("GUIDED")[0] and s.arm()[0]
    loc = fc.current_location()
    assert fc.home == pytest.approx(loc, abs=1e-6)       # moved to the arming location
    assert s.disarm()[0]
    n0, e0, d0 = fc.home_ned()
    target = (fc.home[0] + 1e-4, fc.home[1], fc.home[2] + 1.0)   # 11 m north, 1 m up, locked
    assert fc.set_home(*target) == (True, "")
    n, e, d = fc.home_ned()
    assert (n - n0, e - e0, d - d0) == pytest.approx((11.13, 0.0, -1.0), abs=0.02)
    assert s.arm()[0]
    assert fc.home == target                             # a locked home survives arming


# --- LOITER / POSHOLD ---------------------------------------------------------------------------------
def test_loiter_hold_and_full_stick_speed():
    s = boot(seed=14)
    fc = s.fc
    guided_takeoff(s, 10.0)
    s.run_for(2.0)
    s.set_rc(3, THR_MID)
    assert s.set_mode("LOITER") == (True, "")
    p0 = pos(s)
    err = watch(s, 20.0, lambda sim: math.dist(pos(sim), p0))
    assert max(err) < 1.5, f"loiter hold error up to {max(err):.2f} m"
    # full forward stick (nose down, heading north): settles at LOIT_SPEED
    s.set_rc(2, STICK_LOW)
    track = watch(s, 22.0, lambda sim: (hspeed(sim), vel(sim)[0], pos(sim)[2]))
    v_end = sum(t[0] for t in track[-40:]) / 40
    assert v_end == pytest.approx(12.5, rel=0.1), f"speed {v_end:.2f} m/s"
    assert all(t[1] > 0.0 for t in track[-40:])                      # going north
    assert max(abs(t[2] - p0[2]) for t in track) < 1.0               # altitude held
    # sticks centred: brakes and holds again
    s.set_rc(2, THR_MID)
    assert s.run_until(lambda sim: hspeed(sim) < 0.3, 20.0)
    s.run_for(2.0)
    p1 = pos(s)
    err = watch(s, 5.0, lambda sim: math.dist(pos(sim), p1))
    assert max(err) < 1.0
    # throttle high: climbs at PILOT_SPEED_UP like ALT_HOLD
    s.set_rc(3, THR_HIGH)
    climbs = watch(s, 5.0, lambda sim: vel(sim)[2])
    assert sum(climbs[-40:]) / 40 == pytest.approx(2.5, abs=0.3)
    s.set_rc(3, THR_MID)
    s.run_for(3.0)
    # POSHOLD (flown as LOITER here) holds as well
    assert s.set_mode("POSHOLD") == (True, "")
    s.run_for(1.0)
    p2 = pos(s)
    err = watch(s, 8.0, lambda sim: math.dist(pos(sim), p2))
    assert max(err) < 1.5


# --- RTL ------------------------------------------------------------------------------------------------
def test_rtl_from_30m_returns_lands_and_disarms():
    s = boot(seed=15)
    fc = s.fc
    guided_takeoff(s, 10.0)
    fly_to(s, 30.0, 0.0, -10.0)
    s.run_for(2.0)
    assert s.set_mode("RTL") == (True, "")
    states, alts = [], []

    def log(sim):
        if not states or states[-1] != fc.mode.state:
            states.append(fc.mode.state)
        alts.append(pos(sim)[2])
    s.tick_hooks.append(log)
    assert s.run_until(lambda sim: not sim.fc.armed, 120.0), f"still armed in {fc.mode.state}"
    s.tick_hooks.clear()
    assert states == ["initial_climb", "return_home", "loiter_at_home", "land"]
    assert max(alts) == pytest.approx(15.0, abs=0.6)                 # RTL_ALT
    n, e, u = pos(s)
    assert math.hypot(n, e) < 2.0, f"landed {math.hypot(n, e):.2f} m from home"
    assert u < 0.2 and fc.land_complete and fc.arming.last_method == "landed"


def test_rtl_refused_without_home_when_armed():
    s = boot(seed=16)
    fc = s.fc
    assert s.set_mode("RTL") == (True, "")              # disarmed: anything goes
    assert s.arm()[0] is False                            # RTL is not armable
    assert s.set_mode("GUIDED")[0]


# --- BRAKE ---------------------------------------------------------------------------------------------
def test_brake_stops_from_5_m_s():
    s = boot(seed=17)
    fc = s.fc
    guided_takeoff(s, 10.0)
    for _ in range(40):
        fc.guided_velocity_ned(5.0, 0.0, 0.0)
        s.run_for(0.2)
    assert hspeed(s) == pytest.approx(5.0, abs=0.3)
    p0 = pos(s)
    assert s.set_mode("BRAKE") == (True, "")
    t0 = s.time_s
    assert s.run_until(lambda sim: hspeed(sim) < 0.2, 15.0)
    t_stop, d_stop = s.time_s - t0, math.dist(pos(s)[:2], p0[:2])
    # >= v^2 / (2 g tan 30deg) = 2.2 m physically; ArduPilot's shaping (decel 7.5 m/s^2, jerk
    # PSC_JERK_XY 5 m/s^3: time constant 1.5 s) gives about 9 m
    assert 2.2 < d_stop < 12.0, f"stopped in {d_stop:.1f} m"
    assert t_stop < 10.0
    p1 = pos(s)
    drift = watch(s, 5.0, lambda sim: math.dist(pos(sim), p1))
    assert max(drift) < 1.0
    assert abs(pos(s)[2] - p0[2]) < 0.7


# --- without GPS ----------------------------------------------------------------------------------------
def test_no_gps_nav_modes_refused():
    s = boot(seed=18, SIM_GPS_DISABLE=1)
    fc = s.fc
    assert not fc.est.gps_ok and fc.home is None
    assert s.set_mode("GUIDED") == (True, "")            # disarmed: allowed, arming is not
    ok, why = s.arm()
    assert not ok and "Need Position Estimate" in why
    assert fc.set_home_to_current()[0] is False
    assert s.set_mode("ALT_HOLD")[0]
    s.set_rc(3, THR_MID)
    s.run_for(0.5)
    assert s.arm()[0]
    s.run_for(1.0)
    for num in NAV_MODES:
        name = fc.modes[num].display_name or M.MODES[num]
        assert s.set_mode(num) == (False, f"Mode change to {name} failed: requires position"), num
        assert fc.mode_num == M.ALT_HOLD
    assert s.set_mode("GUIDED_NOGPS") == (True, "")        # attitude only: no position needed


def test_gps_loss_in_loiter_lands():
    s = boot(seed=19)
    fc = s.fc
    guided_takeoff(s, 8.0)
    s.set_rc(3, THR_MID)
    assert s.set_mode("LOITER")[0]
    s.run_for(1.0)
    seen = []
    s.add_fc_sink(lambda fc_, t_us: seen.extend(fc_.messages + fc_.mode_changes))
    s.params.set("SIM_GPS_DISABLE", 1)
    t0 = s.time_s
    assert s.run_until(lambda sim: sim.fc.mode_num == M.LAND, 5.0)
    assert 0.9 <= s.time_s - t0 <= 2.0                    # the estimator's 1 s GPS timeout
    assert any(isinstance(x[1], str) and "EKF Failsafe" in x[1] for x in seen)
    assert (M.LAND, M.MODE_REASONS["ekf_failsafe"]) in seen
    assert s.run_until(lambda sim: not sim.fc.armed, 60.0)   # LAND (no GPS) lands and disarms
