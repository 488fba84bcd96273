"""CONDITION_YAW and RUN_PREARM_CHECKS over MAVLink (pymavlink, loopback), ArduCopter results."""

from __future__ import annotations

import math

from gcs_harness import M2, c, command, st, take_off, wait_msg, wait_text  # noqa: F401 (fixtures)
from mavlink_defs import modes as M


def yaw_deg(st) -> float:
    with st.lock:
        return math.degrees(st.sim.plant.euler()[2])


def target_yaw_deg(st) -> float:
    with st.lock:
        return st.sim.fc.telemetry.des_yaw_deg


def off(a, b) -> float:
    return abs(((a - b + 180.0) % 360.0) - 180.0)


def mean_yaw_off(st, c, target, seconds=2.0) -> float:
    """Mean |yaw - target| (deg) over some sim seconds: the yaw loop swings ~10 deg about its target."""
    errs = []
    with st.lock:
        end = st.sim.time_s + seconds
    st.wait_until(lambda s: errs.append(off(math.degrees(s.plant.euler()[2]), target)) or s.time_s >= end,
                  seconds + 1, beat=c)
    return sum(errs) / len(errs)


def test_run_prearm_checks_reports_and_is_rejected_while_armed(st, c):
    c.mav.param_set_send(1, 1, b"SIM_RC_FAIL", 1, M2.MAV_PARAM_TYPE_INT8)      # no RC: a pre-arm failure
    assert wait_msg(c, "PARAM_VALUE", 10, lambda m: m.param_id == "SIM_RC_FAIL") is not None
    st.wait_sim(0.5)
    ack = command(c, M2.MAV_CMD_RUN_PREARM_CHECKS)
    assert ack.result == M2.MAV_RESULT_ACCEPTED
    assert wait_text(c, r"^PreArm: ", 5) is not None
    c.mav.param_set_send(1, 1, b"SIM_RC_FAIL", 0, M2.MAV_PARAM_TYPE_INT8)
    assert wait_msg(c, "PARAM_VALUE", 10, lambda m: m.param_id == "SIM_RC_FAIL") is not None
    take_off(st, c, 3.0)
    assert command(c, M2.MAV_CMD_RUN_PREARM_CHECKS).result == M2.MAV_RESULT_TEMPORARILY_REJECTED


def test_condition_yaw_turns_guided_at_the_asked_rate(st, c):
    take_off(st, c, 4.0)
    st.wait_sim(1.0)
    y0 = yaw_deg(st)
    assert command(c, M2.MAV_CMD_CONDITION_YAW, 400, 30, 0, 0).result == M2.MAV_RESULT_FAILED   # heading > 360
    assert command(c, M2.MAV_CMD_CONDITION_YAW, 90, 0, 0, 2).result == M2.MAV_RESULT_FAILED     # param4 not 0/1
    target = (y0 + 90.0) % 360.0
    ack = command(c, M2.MAV_CMD_CONDITION_YAW, target, 30, 1, 0)     # absolute, 30 deg/s, clockwise
    assert ack.result == M2.MAV_RESULT_ACCEPTED
    turning = []                                         # (t, GUIDED's yaw target) while it turns

    def record(s):
        g = s.fc.modes[M.GUIDED]
        if g.yaw_offset != 0.0:
            turning.append((s.time_s, math.degrees(g.yaw_fixed)))
        return bool(turning) and g.yaw_offset == 0.0
    assert st.wait_until(record, 6.0, beat=c)
    (t1, y1), (t2, y2) = turning[0], turning[-1]
    rate = ((y2 - y1) % 360.0) / (t2 - t1)
    assert 27.0 < rate < 33.0, rate                      # the target turns clockwise at 30 deg/s
    st.wait_sim(1.0)
    assert off(target_yaw_deg(st), target) < 1.0
    assert mean_yaw_off(st, c, target) < 8.0
    # relative, counter-clockwise 45 deg at the default rate (ATC_SLEW_YAW)
    assert command(c, M2.MAV_CMD_CONDITION_YAW, 45, 0, -1, 1).result == M2.MAV_RESULT_ACCEPTED
    st.wait_sim(1.5)
    assert off(target_yaw_deg(st), target - 45.0) < 1.0
    st.wait_sim(2.0)                                     # the fast turn overshoots and swings
    assert mean_yaw_off(st, c, target - 45.0) < 8.0
    assert st.sim.fc.mode_num == M.GUIDED


def user_takeoff(st, c, mode, alt_m, param3):
    """Mode, throttle stick at mid, arm, NAV_TAKEOFF (COMMAND_LONG): its ACK result."""
    with st.lock:
        st.sim.set_rc(3, 1500)
    assert command(c, M2.MAV_CMD_DO_SET_MODE, M2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode).result == 0
    assert command(c, M2.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M2.MAV_RESULT_ACCEPTED
    return command(c, M2.MAV_CMD_NAV_TAKEOFF, 0, 0, param3, 0, 0, 0, alt_m).result


def test_nav_takeoff_in_alt_hold_needs_pilot_navigation_and_climbs(st, c):
    # 4.5.7 binary, ALT_HOLD armed on the ground: param3 0 FAILED, param3 1 ACCEPTED, again FAILED
    assert user_takeoff(st, c, M.ALT_HOLD, 5.0, 0) == M2.MAV_RESULT_FAILED
    assert command(c, M2.MAV_CMD_NAV_TAKEOFF, 0, 0, 1, 0, 0, 0, 5.0).result == M2.MAV_RESULT_ACCEPTED
    assert st.wait_until(lambda s: s.altitude_m() > 4.5, 20, beat=c), st.sim.altitude_m()
    st.wait_sim(3.0)
    assert abs(st.sim.altitude_m() - 5.0) < 0.7 and st.sim.fc.mode_num == M.ALT_HOLD
    assert command(c, M2.MAV_CMD_NAV_TAKEOFF, 0, 0, 1, 0, 0, 0, 8.0).result == M2.MAV_RESULT_FAILED


def test_nav_takeoff_in_loiter_climbs_and_holds_position(st, c):
    assert user_takeoff(st, c, M.LOITER, 4.0, 0) == M2.MAV_RESULT_ACCEPTED
    assert st.wait_until(lambda s: s.altitude_m() > 3.6, 20, beat=c), st.sim.altitude_m()
    st.wait_sim(3.0)
    with st.lock:
        sn = st.sim.plant.snap
        assert abs(-sn.pd - 4.0) < 0.6 and math.hypot(sn.pn, sn.pe) < 1.0


def aux(c, function, position):
    return command(c, M2.MAV_CMD_DO_AUX_FUNCTION, function, position).result


def test_aux_functions_on_the_ground_and_in_flight(st, c):
    # on the ground: a mode function high, then low returns to the mode switch's mode (FLTMODE1)
    assert aux(c, 70, 2) == M2.MAV_RESULT_ACCEPTED                         # ALTHOLD
    assert st.wait_until(lambda s: s.fc.mode_num == M.ALT_HOLD, 1.0, beat=c)
    assert aux(c, 70, 0) == M2.MAV_RESULT_ACCEPTED
    assert st.wait_until(lambda s: s.fc.mode_num == M.STABILIZE, 1.0, beat=c)
    assert aux(c, 153, 2) == M2.MAV_RESULT_ACCEPTED                        # ARMDISARM high: arm
    assert st.wait_until(lambda s: s.fc.armed, 1.0, beat=c)
    assert aux(c, 153, 0) == M2.MAV_RESULT_ACCEPTED
    assert st.wait_until(lambda s: not s.fc.armed, 1.0, beat=c)
    # as the 4.5.7 binary: an unknown function FAILED with its text, a position above 2 DENIED
    assert aux(c, 9999, 2) == M2.MAV_RESULT_FAILED
    assert aux(c, 4, 3) == M2.MAV_RESULT_DENIED
    assert aux(c, 9, 2) == M2.MAV_RESULT_FAILED                            # camera trigger: not emulated
    # in flight: RTL (4) high, as the binary in ALT_HOLD
    take_off(st, c, 4.0)
    assert aux(c, 4, 2) == M2.MAV_RESULT_ACCEPTED
    assert st.wait_until(lambda s: s.fc.mode_num == M.RTL, 1.0, beat=c)
    assert aux(c, 18, 2) == M2.MAV_RESULT_ACCEPTED                         # LAND
    assert st.wait_until(lambda s: s.fc.mode_num == M.LAND, 1.0, beat=c)


def test_do_set_servo_sets_a_free_output_not_a_motor(st, c):
    assert command(c, M2.MAV_CMD_DO_SET_SERVO, 1, 1700).result == M2.MAV_RESULT_FAILED     # a motor (binary: same)
    assert wait_text(c, r"Channel 1 is already in use", 5) is not None
    assert command(c, M2.MAV_CMD_DO_SET_SERVO, 9, 1700).result == M2.MAV_RESULT_ACCEPTED
    assert command(c, M2.MAV_CMD_DO_SET_SERVO, 17, 1700).result == M2.MAV_RESULT_FAILED
    assert command(c, M2.MAV_CMD_REQUEST_MESSAGE, M2.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW).result == M2.MAV_RESULT_ACCEPTED
    m = wait_msg(c, "SERVO_OUTPUT_RAW", 5)
    assert m is not None and m.servo9_raw == 1700 and m.servo1_raw != 1700


def test_pause_stops_guided_and_continue_resumes(st, c):
    take_off(st, c, 5.0)
    pos_only = 0xFF8                            # SET_POSITION_TARGET_LOCAL_NED: position only
    c.mav.set_position_target_local_ned_send(0, 1, 1, M2.MAV_FRAME_LOCAL_NED, pos_only, 40.0, 0, -5.0,
                                             0, 0, 0, 0, 0, 0, 0, 0)
    assert st.wait_until(lambda s: math.hypot(s.plant.snap.vn, s.plant.snap.ve) > 3.0, 15, beat=c)
    assert command(c, M2.MAV_CMD_DO_PAUSE_CONTINUE, 0).result == M2.MAV_RESULT_ACCEPTED
    st.wait_sim(4.0)                            # WPNAV_ACCEL brakes the ~5 m/s in a few seconds
    with st.lock:
        sn = st.sim.plant.snap
        stopped_n, speed = sn.pn, math.hypot(sn.vn, sn.ve)
    assert speed < 0.5 and stopped_n < 35.0, (speed, stopped_n)
    st.wait_sim(2.0)
    assert abs(st.sim.plant.snap.pn - stopped_n) < 0.5           # holds there
    assert command(c, M2.MAV_CMD_DO_PAUSE_CONTINUE, 3).result == M2.MAV_RESULT_DENIED
    assert command(c, M2.MAV_CMD_DO_PAUSE_CONTINUE, 1).result == M2.MAV_RESULT_ACCEPTED
    assert st.wait_until(lambda s: abs(s.plant.snap.pn - 40.0) < 1.5, 30, beat=c), st.sim.plant.snap.pn
    # a mode without pause (as the 4.5.7 binary in ALT_HOLD): FAILED, "Failed to pause"
    with st.lock:
        st.sim.set_rc(3, 1500)
    assert command(c, M2.MAV_CMD_DO_SET_MODE, M2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.ALT_HOLD).result == 0
    assert command(c, M2.MAV_CMD_DO_PAUSE_CONTINUE, 0).result == M2.MAV_RESULT_FAILED
    assert wait_text(c, "Failed to pause", 5) is not None


def climb_rate_of_leg(st, c, down_m):
    """Send a position target straight above/below; the steadiest vertical speed (m/s) of the leg."""
    c.mav.set_position_target_local_ned_send(0, 1, 1, M2.MAV_FRAME_LOCAL_NED, 0xFF8, 0, 0, down_m,
                                             0, 0, 0, 0, 0, 0, 0, 0)
    speeds = []
    st.wait_until(lambda s: speeds.append(-s.plant.snap.vd) or abs(s.plant.snap.pd - down_m) < 0.3, 40, beat=c)
    speeds.sort(key=abs)
    return speeds[int(0.9 * len(speeds))]                         # 90th percentile of |speed|


def test_do_change_speed_climb_and_descent_in_guided(st, c):
    take_off(st, c, 3.0)
    st.wait_sim(1.0)
    assert command(c, M2.MAV_CMD_DO_CHANGE_SPEED, 2, 1.0, -1).result == M2.MAV_RESULT_ACCEPTED
    up = climb_rate_of_leg(st, c, -13.0)
    assert 0.85 < up < 1.15, up                                   # WPNAV_SPEED_UP would be 2.5 m/s
    assert command(c, M2.MAV_CMD_DO_CHANGE_SPEED, 3, 0.5, -1).result == M2.MAV_RESULT_ACCEPTED
    down = climb_rate_of_leg(st, c, -9.0)
    assert -0.6 < down < -0.4, down                               # WPNAV_SPEED_DN would be 1.5 m/s
    # ALT_HOLD has no WP legs: FAILED, as the 4.5.7 binary
    with st.lock:
        st.sim.set_rc(3, 1500)
    assert command(c, M2.MAV_CMD_DO_SET_MODE, M2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.ALT_HOLD).result == 0
    assert command(c, M2.MAV_CMD_DO_CHANGE_SPEED, 2, 1.5, -1).result == M2.MAV_RESULT_FAILED
