"""SIM_ parameters act on a running vehicle at once, set over MAVLink (pymavlink, loopback).

One GUIDED hover at 5 m takes each fault in turn, as a ground station's test script would:
SIM_ENGINE_FAIL/MUL (the controller works the weakened motor harder), SIM_WIND_SPD/DIR with
SIM_WIND_T (the vehicle leans into the wind to hold position), SIM_GPS_DISABLE (no fix), and
SIM_RC_FAIL (the radio failsafe's RTL). Plus the SIM_WIND_T height profile as numbers.
"""

from __future__ import annotations

import math

import time

from gcs_harness import M2, RunProcess, c, command, st, take_off, wait_msg  # noqa: F401 (fixtures)
import pytest

from mavlink_defs import modes as M
from quad_sitl.sim.sim_faults import wind_at_height


def test_wind_height_profile_as_sitl():
    assert wind_at_height(3.0, 8.0, 0, 60.0, 0.01) == pytest.approx(3.0 * math.sqrt(8.0 / 60.0))  # ~1.1 m/s
    assert wind_at_height(3.0, 90.0, 0, 60.0, 0.01) == 3.0
    assert wind_at_height(3.0, -1.0, 0, 60.0, 0.01) == 0.0
    assert wind_at_height(3.0, 8.0, 1, 60.0, 0.01) == 3.0
    assert wind_at_height(3.0, 10.0, 2, 60.0, 0.01) == pytest.approx(2.5)
    assert wind_at_height(0.2, 10.0, 2, 60.0, 0.01) == 0.0                  # never negative


def set_param(cl, name, value):
    cl.mav.param_set_send(1, 1, name.encode(), float(value), M2.MAV_PARAM_TYPE_REAL32)
    m = wait_msg(cl, "PARAM_VALUE", 10, lambda m: m.param_id == name)
    assert m is not None and m.param_value == pytest.approx(value), name


def mean_over(st, seconds, fn, beat):
    vals = []
    end = st.sim.time_us + int(seconds * 1e6)
    st.wait_until(lambda s: vals.append(fn(s)) or s.time_us >= end, seconds + 1, beat=beat)
    return sum(vals) / len(vals)


def test_sim_faults_act_at_once_over_mavlink(st, c):
    take_off(st, c, 5.0)
    st.wait_sim(3.0)
    spread = lambda s: s.servo_out_us[0] - sum(s.servo_out_us[1:]) / 3.0  # noqa: E731 (motor 1 over the rest)
    base = mean_over(st, 2.0, spread, c)

    # motor 1 (servo index 0) gets 60 % of its PWM travel: the FC asks it for more
    set_param(c, "SIM_ENGINE_FAIL", 0)
    set_param(c, "SIM_ENGINE_MUL", 0.6)
    st.wait_sim(2.0)
    weak = mean_over(st, 2.0, spread, c)
    assert weak - base > 200.0, (base, weak)          # 408 us measured
    assert command(c, M2.MAV_CMD_REQUEST_MESSAGE, M2.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW).result == M2.MAV_RESULT_ACCEPTED
    m = wait_msg(c, "SERVO_OUTPUT_RAW", 5)
    assert m is not None and m.servo1_raw - (m.servo2_raw + m.servo3_raw + m.servo4_raw) / 3.0 > 80.0
    set_param(c, "SIM_ENGINE_MUL", 1.0)
    st.wait_sim(3.0)
    assert abs(st.sim.altitude_m() - 5.0) < 1.0

    # 6 m/s from the north at every height: to hold position the vehicle pitches nose down into it
    set_param(c, "SIM_WIND_T", 1)
    set_param(c, "SIM_WIND_DIR", 0)
    set_param(c, "SIM_WIND_SPD", 6)
    st.wait_sim(6.0)
    pitch = mean_over(st, 2.0, lambda s: s.plant.euler()[1], c)
    # the vehicle's drag at 6 m/s: rotor 0.30 N/(m/s) x 6 + parasitic 0.02 x 36 = 2.5 N against
    # 9.4 N of weight: atan(2.5 / 9.4) = 15 deg
    assert -18.0 < math.degrees(pitch) < -12.0, math.degrees(pitch)
    with st.lock:
        drift_m = math.hypot(st.sim.plant.snap.pn, st.sim.plant.snap.pe)
    assert drift_m < 3.0
    set_param(c, "SIM_WIND_SPD", 0)

    # shove: 15 m/s/s along body x for 400 ms (6 m/s of push), then SIM_SHOVE_TIME is 0 again
    st.wait_sim(4.0)
    peak = {"v": 0.0, "r": 0.0}

    def track(s):
        sn = s.plant.snap
        peak["v"], peak["r"] = max(peak["v"], math.hypot(sn.vn, sn.ve)), max(peak["r"], abs(sn.r))
        return False

    set_param(c, "SIM_SHOVE_X", 15)
    set_param(c, "SIM_SHOVE_TIME", 400)
    st.wait_until(track, 2.0, beat=c)
    assert 1.5 < peak["v"] < 6.0, peak
    c.mav.param_request_read_send(1, 1, b"SIM_SHOVE_TIME", -1)
    assert wait_msg(c, "PARAM_VALUE", 5, lambda m: m.param_id == "SIM_SHOVE_TIME").param_value == 0
    # twist: 30 rad/s/s about body z for 300 ms
    peak["r"] = 0.0
    set_param(c, "SIM_TWIST_Z", 30)
    set_param(c, "SIM_TWIST_TIME", 300)
    st.wait_until(track, 2.0, beat=c)
    assert 2.0 < peak["r"] < 9.0, peak

    # no GPS fix while SIM_GPS_DISABLE is 1
    set_param(c, "SIM_GPS_DISABLE", 1)
    assert st.wait_until(lambda s: s.frame.gps_fix == 0, 2.0, beat=c)
    set_param(c, "SIM_GPS_DISABLE", 0)
    assert st.wait_until(lambda s: s.frame.gps_fix == 3, 2.0, beat=c)

    # a pack of 11.7 V full (not 12.6) sags at once; a 0.05 Ah pack (not 2.6) drains 52x faster
    v0 = mean_over(st, 0.5, lambda s: s.plant.snap.voltage_v, c)
    set_param(c, "SIM_BATT_VOLTAGE", 11.7)
    st.wait_sim(0.5)
    v1 = mean_over(st, 0.5, lambda s: s.plant.snap.voltage_v, c)
    assert 0.5 < v0 - v1 < 1.3, (v0, v1)
    rate = lambda: (st.sim.plant.battery.soc, st.sim.time_us)  # noqa: E731
    with st.lock:
        a = rate()
    st.wait_sim(2.0)
    with st.lock:
        b = rate()
    set_param(c, "SIM_BATT_CAP_AH", 0.05)
    with st.lock:
        b2 = rate()
    st.wait_sim(2.0)
    with st.lock:
        d = rate()
    slow, fast = (a[0] - b[0]) / (b[1] - a[1]), (b2[0] - d[0]) / (d[1] - b2[1])
    assert fast / slow == pytest.approx(2.6 / 0.05, rel=0.25), (slow, fast)

    # no RC pulses: radio failsafe, RTL (FS_THR_ENABLE 1 with home and GPS)
    set_param(c, "SIM_RC_FAIL", 1)
    assert st.wait_until(lambda s: s.fc.mode_num == M.RTL, 3.0, beat=c), st.sim.fc.mode_name


def sim_s_per_wall_s(cl, wall_s=1.5) -> float:
    def boot_s():
        assert command(cl, M2.MAV_CMD_REQUEST_MESSAGE, M2.MAVLINK_MSG_ID_SYSTEM_TIME).result == M2.MAV_RESULT_ACCEPTED
        return wait_msg(cl, "SYSTEM_TIME", 5).time_boot_ms * 1e-3, time.monotonic()
    t0, w0 = boot_s()
    time.sleep(wall_s)
    t1, w1 = boot_s()
    return (t1 - t0) / (w1 - w0)


def test_sim_speedup_paces_quad_sitl_run_at_once(tmp_path):
    run = RunProcess("--no-log", state_dir=tmp_path, speedup="2")
    try:
        cl = run.connect()
        assert sim_s_per_wall_s(cl) == pytest.approx(2.0, rel=0.2)
        set_param(cl, "SIM_SPEEDUP", 6)
        assert sim_s_per_wall_s(cl) == pytest.approx(6.0, rel=0.2)
    finally:
        assert run.stop() == 0
