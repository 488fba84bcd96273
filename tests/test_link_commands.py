"""Commands, modes, RC override and manual control with a real pymavlink client over loopback.

The in-process Simulation (real FC, sensors, plant) runs on a thread paced at a few x real
time; "truth" (altitude, motor PWM, RC inputs) is read from the sim under its lock.
"""

from __future__ import annotations

import math
import time

import pytest

from gcs_harness import c, st  # noqa: F401 - the shared emulator and GPS client fixtures
from gcs_harness import (M2, arm_when_ready, client, collect, command, drain,
                         set_mode, take_off, wait_msg, wait_text)
from mavlink_defs import modes as M





def test_arm_refused_with_throttle_high_then_forced(st, c):
    with st.lock:
        st.sim.set_rc(3, 1600)
    st.wait_sim(0.2)
    drain(c)
    ack = command(c, M2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == M2.MAV_RESULT_FAILED
    assert ack.target_system == 255 and ack.target_component == 190
    assert wait_text(c, r"^PreArm: Throttle too high$", 5) is not None
    assert not st.sim.fc.armed
    ack = command(c, M2.MAV_CMD_COMPONENT_ARM_DISARM, 1, 2989)              # force: mandatory checks only
    assert ack.result == M2.MAV_RESULT_ACCEPTED and st.sim.fc.armed
    hb = wait_msg(c, "HEARTBEAT", 5, lambda m: m.base_mode & M2.MAV_MODE_FLAG_SAFETY_ARMED)
    assert hb is not None
    with st.lock:
        st.sim.set_rc(3, 1000)
    ack = command(c, M2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)
    assert ack.result == M2.MAV_RESULT_ACCEPTED and not st.sim.fc.armed
    assert command(c, M2.MAV_CMD_COMPONENT_ARM_DISARM, 7).result == M2.MAV_RESULT_UNSUPPORTED


def test_modes_by_do_set_mode_and_set_mode_message(st, c):
    assert set_mode(c, M.ALT_HOLD).result == M2.MAV_RESULT_ACCEPTED
    assert wait_msg(c, "HEARTBEAT", 5, lambda m: m.custom_mode == M.ALT_HOLD) is not None
    c.mav.set_mode_send(1, M2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.STABILIZE)
    ack = wait_msg(c, "COMMAND_ACK", 5, lambda m: m.command == M2.MAVLINK_MSG_ID_SET_MODE)
    assert ack is not None and ack.result == M2.MAV_RESULT_ACCEPTED          # ArduPilot acks SET_MODE as 11
    assert st.sim.fc.mode_num == M.STABILIZE
    ack = set_mode(c, 99)
    assert ack.result == M2.MAV_RESULT_FAILED
    assert wait_text(c, "99", 5) is not None
    ack = command(c, M2.MAV_CMD_DO_SET_MODE, 0, M.ALT_HOLD)                 # no CUSTOM_MODE flag
    assert ack.result == M2.MAV_RESULT_FAILED and st.sim.fc.mode_num == M.STABILIZE


def test_unknown_and_command_int_variants(st, c):
    assert command(c, 31999).result == M2.MAV_RESULT_UNSUPPORTED
    assert command(c, 31999, use_int=True).result == M2.MAV_RESULT_UNSUPPORTED
    ack = command(c, M2.MAV_CMD_REQUEST_MESSAGE, M2.MAVLINK_MSG_ID_AUTOPILOT_VERSION, use_int=True)
    assert ack.result == M2.MAV_RESULT_ACCEPTED
    c.mav.command_long_send(1, 1, M2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 1, 0, 0, 0, 0, 0, 0)
    got = collect(c, 1.5, ["COMMAND_ACK", "AUTOPILOT_VERSION"])
    assert {m.get_type() for m in got} == {"COMMAND_ACK", "AUTOPILOT_VERSION"}
    ack = command(c, M2.MAV_CMD_DO_SET_MODE, 1, M.ALT_HOLD, use_int=True)
    assert ack.result == M2.MAV_RESULT_ACCEPTED and st.sim.fc.mode_num == M.ALT_HOLD
    c.mav.command_long_send(1, 1, M2.MAV_CMD_DO_SEND_BANNER, 0, 0, 0, 0, 0, 0, 0, 0)
    got = collect(c, 1.5, ["COMMAND_ACK", "STATUSTEXT"])
    assert any(m.get_type() == "STATUSTEXT" and m.text.startswith("ArduCopter V4") for m in got)
    assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [M2.MAV_RESULT_ACCEPTED]
    assert command(c, M2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5).result == M2.MAV_RESULT_FAILED  # disarmed


def test_every_command_gets_exactly_one_ack(st, c):
    cmds = [400, 176, 22, 21, 20, 179, 512, 511, 520, 241, 209, 178, 192, 42428, 31000, 0, 65535, 185, 224]
    drain(c)
    for i, cmd in enumerate(cmds):
        params = [float(i % 3), float("nan") if i % 4 == 0 else 1e9, -1, 0, 0, 0, float("inf")]
        c.mav.command_long_send(1, 1, cmd, 0, *params)
        c.mav.command_int_send(1, 1, 3, cmd, 0, 0, *params[:4], 2**31 - 1, -2**31, params[6])
    acks = collect(c, 3.0, "COMMAND_ACK")
    assert sorted(a.command for a in acks) == sorted(cmds * 2)
    assert st.server.protocol("commands").stats["errors"] == 0
    assert not st.server.handler_errors


def test_calibration_gyro_baro_and_refused_armed(st, c):
    ack = command(c, M2.MAV_CMD_PREFLIGHT_CALIBRATION, 1, 0, 1)
    assert ack.result == M2.MAV_RESULT_ACCEPTED
    assert wait_text(c, r"^Barometer calibration complete$", 5) is not None
    assert st.wait_until(lambda s: s.fc.est.healthy, 10)
    assert command(c, M2.MAV_CMD_PREFLIGHT_CALIBRATION).result == M2.MAV_RESULT_UNSUPPORTED
    assert arm_when_ready(c, force=True).result == M2.MAV_RESULT_ACCEPTED
    assert command(c, M2.MAV_CMD_PREFLIGHT_CALIBRATION, 1).result == M2.MAV_RESULT_FAILED
    assert wait_text(c, "disarm first", 5) is not None


def test_motor_test_spins_the_chosen_motor(st, c):
    fc = st.sim.fc
    for seq in (1, 3):
        ack = command(c, M2.MAV_CMD_DO_MOTOR_TEST, seq, M2.MOTOR_TEST_THROTTLE_PERCENT, 30, 1.0, 0)
        assert ack.result == M2.MAV_RESULT_ACCEPTED
        st.wait_sim(0.2)
        with st.lock:
            pwm = list(st.sim.plant.snap.pwm_us)
            idx = fc.motors.motor_index_for_test_seq(seq)
        assert pwm[idx] == pytest.approx(1300, abs=1) and all(p == pytest.approx(1000) for i, p in enumerate(pwm)
                                                              if i != idx), pwm
        assert st.wait_until(lambda s: not s.fc.motor_test_active, 3.0)
    ack = command(c, M2.MAV_CMD_DO_MOTOR_TEST, 2, M2.MOTOR_TEST_THROTTLE_PWM, 1500, 0.5, 4)   # sequence of 4
    assert ack.result == M2.MAV_RESULT_ACCEPTED
    seen = set()

    def spinning(s):
        pwm = s.plant.snap.pwm_us
        seen.update(i for i, p in enumerate(pwm) if p > 1400)
        return len(seen) == 4
    assert st.wait_until(spinning, 5.0), seen
    assert command(c, M2.MAV_CMD_DO_MOTOR_TEST, 9, 0, 10, 1).result == M2.MAV_RESULT_DENIED
    # armed and landed: accepted as 4.5.7 (binary); the end of the test disarms
    assert st.wait_until(lambda s: not s.fc.motor_test_active, 5.0)
    assert arm_when_ready(c, force=True).result == M2.MAV_RESULT_ACCEPTED
    drain(c)
    assert command(c, M2.MAV_CMD_DO_MOTOR_TEST, 1, 0, 10, 0.5).result == M2.MAV_RESULT_ACCEPTED
    assert wait_text(c, "^starting motor test$", 5) is not None
    assert wait_text(c, "^finished motor test$", 5) is not None
    assert st.wait_until(lambda s: not s.fc.armed, 2.0)


def test_rc_override_drives_the_throttle_and_times_out(st, c):
    assert arm_when_ready(c).result == M2.MAV_RESULT_ACCEPTED              # STABILIZE, stick low
    ign = 65535
    t_end = time.monotonic() + 20
    while st.sim.altitude_m() < 1.5 and time.monotonic() < t_end:
        c.mav.rc_channels_override_send(1, 1, ign, ign, 1750, ign, ign, ign, ign, ign)
        time.sleep(0.05)
    assert st.sim.altitude_m() >= 1.5, st.sim.altitude_m()
    assert st.sim.rc_channels[2] == 1750 and st.sim.rc_channels[0] == 1500
    c.mav.rc_channels_override_send(1, 1, ign, ign, 0, ign, ign, ign, ign, ign)   # 0 = release
    assert st.wait_until(lambda s: s.rc_channels[2] == 1000, 1.0)
    # another sysid may not override (SYSID_MYGCS = 255)
    other = client(f"udpout:127.0.0.1:{st.port()}", source_system=7)
    other.mav.rc_channels_override_send(1, 1, ign, ign, 1600, ign, ign, ign, ign, ign)
    st.wait_sim(0.3)
    assert st.sim.rc_channels[2] == 1000
    # timeout: RC_OVERRIDE_TIME (3 s) after the last message the radio value is back
    c.mav.rc_channels_override_send(1, 1, ign, ign, 1300, ign, ign, ign, ign, ign)
    assert st.wait_until(lambda s: s.rc_channels[2] == 1300, 1.0)
    t0 = st.sim.time_s
    assert st.wait_until(lambda s: s.rc_channels[2] == 1000, 5.0)
    assert 2.9 <= st.sim.time_s - t0 <= 3.6
    # MANUAL_CONTROL: z 0..1000 onto RC3_MIN..MAX, y -1000..1000 onto RC1 (ArduPilot's scaling)
    lo3, hi3, lo1, hi1 = (st.params.get(n) for n in ("RC3_MIN", "RC3_MAX", "RC1_MIN", "RC1_MAX"))
    want3, want1 = int(lo3 + (hi3 - lo3) * 0.4), int(lo1 + (hi1 - lo1) * 0.75)
    c.mav.manual_control_send(1, 0, 500, 400, 0, 0)
    assert st.wait_until(lambda s: s.rc_channels[2] == want3 and s.rc_channels[0] == want1, 1.0), st.sim.rc_channels
    c.mav.manual_control_send(1, 32767, 32767, 32767, 32767, 0)             # INT16_MAX: release
    assert st.wait_until(lambda s: s.rc_channels[2] == 1000 and s.rc_channels[0] == 1500, 1.0), st.sim.rc_channels


def test_guided_takeoff_land_disarm(st, c):
    take_off(st, c, 5.0)
    assert st.wait_until(lambda s: abs(s.altitude_m() - 5.0) < 0.5, 10)
    assert command(c, M2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 8).result == M2.MAV_RESULT_FAILED  # flying
    ack = command(c, M2.MAV_CMD_COMPONENT_ARM_DISARM, 0)                    # no disarm in flight
    assert ack.result == M2.MAV_RESULT_FAILED and st.sim.fc.armed
    assert command(c, M2.MAV_CMD_NAV_LAND).result == M2.MAV_RESULT_ACCEPTED
    assert wait_msg(c, "HEARTBEAT", 5, lambda m: m.custom_mode == M.LAND) is not None
    assert st.wait_until(lambda s: not s.fc.armed, 60), st.sim.altitude_m()
    assert st.sim.altitude_m() < 0.2


def test_reposition_change_speed_set_home_and_rtl(st, c):
    take_off(st, c, 5.0)
    with st.lock:
        h_lat, h_lon, h_alt = st.sim.fc.home
        pn0, pe0 = st.sim.plant.snap.pn, st.sim.plant.snap.pe
    lat = h_lat + 20.0 / 111319.5                                          # 20 m north
    assert command(c, M2.MAV_CMD_DO_CHANGE_SPEED, 1, 4.0, -1).result == M2.MAV_RESULT_ACCEPTED
    ack = command(c, M2.MAV_CMD_DO_REPOSITION, -1, 1, 0, float("nan"), int(lat * 1e7), int(h_lon * 1e7), 6.0,
                  use_int=True, frame=M2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
    assert ack.result == M2.MAV_RESULT_ACCEPTED
    assert st.wait_until(lambda s: math.hypot(s.plant.snap.pn - pn0 - 20, s.plant.snap.pe - pe0) < 1.5
                         and abs(s.altitude_m() - 6.0) < 0.7, 40)
    # COMMAND_LONG variant: lat/lon degrees, altitude AMSL
    ack = command(c, M2.MAV_CMD_DO_REPOSITION, -1, 1, 0, 0, h_lat + 10.0 / 111319.5, h_lon, h_alt + 6.0)
    assert ack.result == M2.MAV_RESULT_ACCEPTED
    assert st.wait_until(lambda s: abs(s.plant.snap.pn - pn0 - 10) < 1.5, 30)
    ack = command(c, M2.MAV_CMD_DO_REPOSITION, -1, 0, 0, 0, 0, 0, 0, use_int=True, frame=10)   # terrain frame
    assert ack.result == M2.MAV_RESULT_DENIED
    # DO_SET_HOME (given, COMMAND_INT) moves HOME_POSITION; then back to the original
    ack = command(c, M2.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, int((h_lat + 1e-4) * 1e7), int(h_lon * 1e7), h_alt,
                  use_int=True, frame=M2.MAV_FRAME_GLOBAL_INT)
    assert ack.result == M2.MAV_RESULT_ACCEPTED
    assert abs(st.sim.fc.home[0] - (h_lat + 1e-4)) < 1e-7
    assert command(c, M2.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, h_lat, h_lon, h_alt).result == M2.MAV_RESULT_ACCEPTED
    assert command(c, M2.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == M2.MAV_RESULT_ACCEPTED
    assert wait_msg(c, "HEARTBEAT", 5, lambda m: m.custom_mode == M.RTL) is not None
    assert st.wait_until(lambda s: not s.fc.armed, 120), (st.sim.altitude_m(), st.sim.fc.mode_name)
    with st.lock:
        assert math.hypot(st.sim.plant.snap.pn - pn0, st.sim.plant.snap.pe - pe0) < 2.0


def test_gcs_failsafe_lands_when_heartbeats_stop(st, c):
    c.mav.param_set_send(1, 1, b"FS_GCS_ENABLE", 5, 9)
    assert wait_msg(c, "PARAM_VALUE", 5, lambda m: m.param_id == "FS_GCS_ENABLE") is not None
    take_off(st, c, 4.0)
    c.mav.heartbeat_send(M2.MAV_TYPE_GCS, M2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    t0 = st.sim.time_s                        # from here on the client sends no heartbeat
    assert st.wait_until(lambda s: s.fc.mode_num == M.LAND, 10)
    assert 4.5 <= st.sim.time_s - t0 <= 7.0
    assert wait_text(c, "GCS Failsafe", 5) is not None
    assert wait_text(c, "GCS Failsafe Cleared", 5) is not None              # wait_msg sends heartbeats


def test_gcs_failsafe_counts_rc_overrides_as_gcs_traffic(st, c):
    # ArduCopter: RC_CHANNELS_OVERRIDE from SYSID_MYGCS marks the GCS as seen (sysid_myggcs_seen)
    c.mav.param_set_send(1, 1, b"FS_GCS_ENABLE", 1, 9)                     # RTL
    assert wait_msg(c, "PARAM_VALUE", 5, lambda m: m.param_id == "FS_GCS_ENABLE") is not None
    take_off(st, c, 4.0)
    c.mav.heartbeat_send(M2.MAV_TYPE_GCS, M2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    t0 = st.sim.time_s                        # from here on only overrides (every field "ignore")
    ignore = [65535] * 8
    while st.sim.time_s - t0 < 9.0:           # well past FS_GCS_TIMEOUT (5 s)
        c.mav.rc_channels_override_send(1, 1, *ignore)
        st.wait_until(lambda s: s.time_s > t0 + 100, 0.2)
        assert st.sim.fc.mode_num == M.GUIDED and not st.server.protocol("gcs_failsafe").active
    t1 = st.sim.time_s                        # now nothing at all
    assert st.wait_until(lambda s: s.fc.mode_num == M.RTL, 10)
    assert 4.5 <= st.sim.time_s - t1 <= 7.0
