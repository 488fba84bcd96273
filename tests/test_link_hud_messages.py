"""The messages a ground station's HUD and status pages show, over real MAVLink (pymavlink).

Stream groups as ArduCopter 4.5.7 (ESC_TELEMETRY_1_TO_4 in EXTRA3), SERVO_OUTPUT_RAW with all 16
outputs following SERVOn_FUNCTION, ESC telemetry from the simulated rotors, TERRAIN_CHECK answered
with "no terrain".
"""

from __future__ import annotations

import math

import pytest

from gcs_harness import M2, SimThread, client, collect, command, drain, wait_msg
from mavlink_defs.streams import BY_NAME


@pytest.fixture(scope="module")
def st():
    s = SimThread(speedup=10.0)
    yield s
    s.close()


@pytest.fixture(scope="module")
def gcs(st):
    c = client(f"udpout:127.0.0.1:{st.port()}")
    assert c.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
    yield c
    c.close()


def _only_stream(c, name, hz=10):
    c.mav.request_data_stream_send(1, 1, 0, 0, 0)
    c.mav.request_data_stream_send(1, 1, BY_NAME[name].stream_id, hz, 1)


@pytest.mark.parametrize("group,expected", [
    ("EXTENDED_STATUS", {"SYS_STATUS", "POWER_STATUS", "MEMINFO", "MISSION_CURRENT", "GPS_RAW_INT",
                         "NAV_CONTROLLER_OUTPUT"}),
    ("RC_CHANNELS", {"SERVO_OUTPUT_RAW", "RC_CHANNELS"}),
    ("EXTRA3", {"AHRS", "SYSTEM_TIME", "BATTERY_STATUS", "EKF_STATUS_REPORT", "VIBRATION", "ESC_TELEMETRY_1_TO_4"}),
    ("RAW_SENSORS", {"RAW_IMU", "SCALED_PRESSURE"}),     # one IMU: no SCALED_IMU2/3
])
def test_stream_group_contents(st, gcs, group, expected):
    _only_stream(gcs, group)
    st.wait_sim(0.3)
    drain(gcs)
    seen = {m.get_type() for m in collect(gcs, 1.0)} - {"HEARTBEAT", "TIMESYNC", "STATUSTEXT", "PARAM_VALUE"}
    assert seen == expected
    gcs.mav.request_data_stream_send(1, 1, 0, 0, 0)


def test_servo_output_raw_16_outputs_follow_servo_function(st, gcs):
    for name, value in (("SERVO5_FUNCTION", 51), ("SERVO9_FUNCTION", 1)):
        gcs.mav.param_set_send(1, 1, name.encode(), value, M2.MAV_PARAM_TYPE_INT16)
        assert wait_msg(gcs, "PARAM_VALUE", 5, lambda m, n=name: m.param_id == n).param_value == value
    # RC override: channel 1 at 1234 us, channel 9 at 1777 us
    rc = [1234, 0, 0, 0, 0, 0, 0, 0, 1777] + [0] * 9
    _only_stream(gcs, "RC_CHANNELS")
    try:
        m = None
        for _ in range(40):
            gcs.mav.rc_channels_override_send(1, 1, *rc)
            m = wait_msg(gcs, "SERVO_OUTPUT_RAW", 2)
            if m is not None and m.servo5_raw == 1234 and m.servo9_raw == 1777:
                break
        assert m is not None
        assert (m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw) == (1000, 1000, 1000, 1000)  # disarmed
        assert m.servo5_raw == 1234 and m.servo9_raw == 1777                 # RCIN1 / pass-through
        assert [getattr(m, f"servo{i}_raw") for i in (6, 7, 8, 10, 11, 12, 13, 14, 15, 16)] == [0] * 10
        rcm = wait_msg(gcs, "RC_CHANNELS", 2, lambda x: x.chan1_raw == 1234)
        assert rcm is not None and rcm.chancount == 16 and rcm.chan9_raw == 1777
    finally:
        for name in ("SERVO5_FUNCTION", "SERVO9_FUNCTION"):
            gcs.mav.param_set_send(1, 1, name.encode(), 0, M2.MAV_PARAM_TYPE_INT16)
        gcs.mav.request_data_stream_send(1, 1, 0, 0, 0)


def test_esc_telemetry_follows_the_rotors(st, gcs):
    _only_stream(gcs, "EXTRA3")
    try:
        idle = wait_msg(gcs, "ESC_TELEMETRY_1_TO_4", 3)
        assert idle is not None and list(idle.rpm) == [0, 0, 0, 0]
        with st.lock:
            volts = st.sim.frame.batt_voltage_v
        assert all(abs(v * 0.01 - volts) < 0.1 for v in idle.voltage)
        ack = command(gcs, M2.MAV_CMD_DO_MOTOR_TEST, 1, M2.MOTOR_TEST_THROTTLE_PERCENT, 30, 3, 1)
        assert ack is not None and ack.result == M2.MAV_RESULT_ACCEPTED
        st.wait_sim(1.0)                         # spun up; what is queued before is stale
        drain(gcs)
        spin = wait_msg(gcs, "ESC_TELEMETRY_1_TO_4", 3, lambda m: m.rpm[0] > 0)
        assert spin is not None
        with st.lock:
            w = st.sim.plant.snap.omega_rad_s[0]
        assert spin.rpm[0] == pytest.approx(w * 60 / (2 * math.pi), rel=0.05)
        assert list(spin.rpm[1:]) == [0, 0, 0]
        assert spin.count[0] > idle.count[0]
    finally:
        gcs.mav.request_data_stream_send(1, 1, 0, 0, 0)


def test_terrain_check_answered_with_no_terrain(st, gcs):
    drain(gcs)
    gcs.mav.terrain_check_send(-353632610, 1491652300)
    rep = wait_msg(gcs, "TERRAIN_REPORT", 5)
    assert rep is not None
    assert (rep.lat, rep.lon, rep.spacing, rep.terrain_height, rep.pending, rep.loaded) == \
        (-353632610, 1491652300, 0, 0.0, 0, 0)
    # and nothing asks the ground station for terrain (TERRAIN_ENABLE 0 is the only value)
    _only_stream(gcs, "EXTRA3")
    assert not [m for m in collect(gcs, 1.0) if m.get_type() in ("TERRAIN_REQUEST", "TERRAIN_REPORT")]
    gcs.mav.request_data_stream_send(1, 1, 0, 0, 0)
