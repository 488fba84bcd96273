"""The calibration flows over real MAVLink (pymavlink), as ArduCopter 4.5.7 runs them in SITL.

The vehicle is turned "by hand" with ``plant.place`` from a tick hook (at rest in an attitude).
A known accelerometer bias (SIM_ACC1_BIAS) and wrong compass offsets are what the calibrations
must find; the results land in INS_ACCOFFS/INS_ACCSCAL/COMPASS_OFS and the pre-arm checks refuse
an uncalibrated vehicle as ARMING_CHECK asks.
"""

from __future__ import annotations

import math

import pytest

from gcs_harness import M2, SimThread, client, command, drain, wait_msg, wait_text
from quad_sitl.params.store import ParamStore
from quad_sitl.sim.sensors import ACC_RAW_OFS_M_S2, ACC_RAW_SCALE

BIAS = (0.3, -0.2, 0.4)                 # m/s^2, the simulated accelerometer's
# raw = (truth + bias) / raw scale + raw offset: what a 6-position calibration must find
FIT_OFS = tuple(b / s + o for b, s, o in zip(BIAS, ACC_RAW_SCALE, ACC_RAW_OFS_M_S2))
POSITIONS = {1: (0.0, 0.0), 2: (-math.pi / 2, 0.0), 3: (math.pi / 2, 0.0), 4: (0.0, -math.pi / 2),
             5: (0.0, math.pi / 2), 6: (math.pi, 0.0)}       # level, left, right, nose down, nose up, back
ACCELCAL = M2.MAV_CMD_ACCELCAL_VEHICLE_POS


@pytest.fixture
def st():
    p = ParamStore()
    for name, value in (("SIM_ACC1_RND", 0.0), ("SIM_GYR1_RND", 0.0), ("SIM_MAG_RND", 0.0),
                        ("SIM_ACC1_BIAS_X", BIAS[0]), ("SIM_ACC1_BIAS_Y", BIAS[1]), ("SIM_ACC1_BIAS_Z", BIAS[2])):
        p.set(name, value)
    s = SimThread(speedup=20.0, params=p)
    s.wait_sim(2.0)
    yield s
    s.close()


@pytest.fixture
def gcs(st):
    c = client(f"udpout:127.0.0.1:{st.port()}")
    assert c.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
    yield c
    c.close()


def hand(st, hook) -> None:
    """Replace the previous 'hand' tick hook (the link server's hook stays)."""
    with st.lock:
        old = st.__dict__.get("hand")
        if old in st.sim.tick_hooks:
            st.sim.tick_hooks.remove(old)
        st.sim.tick_hooks.append(hook)
        st.hand = hook


def hold(st, roll: float, pitch: float, yaw: float = 0.0) -> None:
    hand(st, lambda sim: sim.plant.place(roll=roll, pitch=pitch, yaw=yaw))


def position_request(c, pos, timeout=10.0):
    return wait_msg(c, "COMMAND_LONG", timeout, lambda m: m.command == ACCELCAL and m.param1 == pos)


def arm_refusal(c) -> str | None:
    drain(c)
    ack = command(c, M2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack is not None
    if ack.result == M2.MAV_RESULT_ACCEPTED:
        command(c, M2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)
        return None
    return wait_text(c, r"^PreArm: ", 5)


def test_six_position_accel_calibration_finds_the_bias(st, gcs):
    ack = command(gcs, M2.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 1)
    assert ack.result == M2.MAV_RESULT_ACCEPTED
    assert wait_text(gcs, r"^Place vehicle level and press any key\.$", 5)
    for pos, (roll, pitch) in POSITIONS.items():
        req = position_request(gcs, pos)                    # asked for (the last sample is taken)
        assert req is not None, f"no request for position {pos}"
        assert (req.target_system, req.target_component) == (0, 0)
        hold(st, roll, pitch)
        st.wait_sim(0.3)                                    # settled in the new attitude
        assert command(gcs, ACCELCAL, pos).result == M2.MAV_RESULT_ACCEPTED
    assert wait_text(gcs, r"^Calibration successful$", 10)
    assert position_request(gcs, M2.ACCELCAL_VEHICLE_POS_SUCCESS) is not None
    p = st.sim.params
    ofs = [p.get(f"INS_ACCOFFS_{ax}") for ax in "XYZ"]
    scale = [p.get(f"INS_ACCSCAL_{ax}") for ax in "XYZ"]
    assert ofs == pytest.approx(FIT_OFS, abs=0.003)
    assert scale == pytest.approx(ACC_RAW_SCALE, abs=0.0005)
    hold(st, 0.0, 0.0)
    st.wait_sim(0.5)
    with st.lock:
        f = st.sim.frame
        assert (f.acc_x, f.acc_y, f.acc_z) == pytest.approx((0.0, 0.0, -9.80665), abs=0.02)
    # a position out of turn is refused
    assert command(gcs, ACCELCAL, 3).result == M2.MAV_RESULT_FAILED


def test_failed_accel_calibration_blocks_arming(st, gcs):
    assert arm_refusal(gcs) is None                       # calibrated (SITL's 0.001 / 1.001) and ready
    assert command(gcs, M2.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 1).result == M2.MAV_RESULT_ACCEPTED
    hold(st, 0.0, 0.0)
    assert command(gcs, ACCELCAL, 2).result == M2.MAV_RESULT_FAILED          # not the position asked for
    assert position_request(gcs, 1) is not None
    assert command(gcs, ACCELCAL, 1).result == M2.MAV_RESULT_ACCEPTED
    assert position_request(gcs, 2) is not None
    assert command(gcs, ACCELCAL, 2).result == M2.MAV_RESULT_ACCEPTED        # still level: same sample
    assert wait_text(gcs, r"^Calibration FAILED$", 5)
    assert position_request(gcs, M2.ACCELCAL_VEHICLE_POS_FAILED) is not None
    assert [st.sim.params.get(f"INS_ACCOFFS_{ax}") for ax in "XYZ"] == [0.0, 0.0, 0.0]
    assert arm_refusal(gcs) == "PreArm: 3D Accel calibration needed"
    st.sim.params.set("ARMING_CHECK", 64)                 # RC checks only: the INS check not asked for
    assert arm_refusal(gcs) is None
    st.sim.params.set("ARMING_CHECK", 1)
    hold(st, 0.0, 0.0)
    st.wait_sim(0.5)                                      # a simple calibration clears it
    assert command(gcs, M2.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 4).result == M2.MAV_RESULT_ACCEPTED
    assert arm_refusal(gcs) is None


def test_press_any_key_ack_and_simple_and_level_calibration(st, gcs):
    # MAVProxy answers the first prompt with a COMMAND_ACK ("press any key")
    assert command(gcs, M2.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 1).result == M2.MAV_RESULT_ACCEPTED
    assert position_request(gcs, 1) is not None
    gcs.mav.command_ack_send(0, 1)
    assert wait_text(gcs, r"^Place vehicle on its LEFT side and press any key\.$", 5)
    assert position_request(gcs, 2) is not None
    # the simple calibration: the level vehicle's offsets, scale 1 (so the z offset takes up the
    # raw scale error on gravity too)
    hold(st, 0.0, 0.0)
    st.wait_sim(0.5)
    assert command(gcs, M2.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 4).result == M2.MAV_RESULT_ACCEPTED
    p = st.sim.params
    level = (BIAS[0], BIAS[1], BIAS[2] - 9.80665)
    want = [(a / s + o) for a, s, o in zip(level, ACC_RAW_SCALE, ACC_RAW_OFS_M_S2)]
    want[2] += 9.80665
    assert [p.get(f"INS_ACCOFFS_{ax}") for ax in "XYZ"] == pytest.approx(want, abs=0.002)
    assert [p.get(f"INS_ACCSCAL_{ax}") for ax in "XYZ"] == [1.0, 1.0, 1.0]
    # level: AHRS trim from a vehicle pitched up 3 degrees
    hold(st, 0.0, math.radians(3.0))
    st.wait_sim(0.5)
    drain(gcs)
    assert command(gcs, M2.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2).result == M2.MAV_RESULT_ACCEPTED
    assert wait_text(gcs, r"^Trim OK: roll=-?0\.00 pitch=3\.00 yaw=0\.00$", 5)
    assert p.get("AHRS_TRIM_Y") == pytest.approx(math.radians(3.0), abs=2e-4)
    hold(st, 0.0, math.radians(20.0))
    st.wait_sim(0.5)
    assert command(gcs, M2.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2).result == M2.MAV_RESULT_FAILED


def test_radio_esc_and_armed_calibration(st, gcs):
    # radio: param4 1 sets the calibrating flag (4.5.7 answers UNSUPPORTED); the GCS reads RC_CHANNELS
    assert command(gcs, M2.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 1).result == M2.MAV_RESULT_UNSUPPORTED
    assert arm_refusal(gcs) == "PreArm: RC calibrating"
    gcs.mav.request_data_stream_send(1, 1, M2.MAV_DATA_STREAM_RC_CHANNELS, 10, 1)
    lo, hi = {}, {}
    for pwm in (1050, 1950, 1500):                        # the pilot moves roll and pitch end to end
        with st.lock:
            st.sim.set_rc(1, pwm)
            st.sim.set_rc(2, 3000 - pwm)
        m = wait_msg(gcs, "RC_CHANNELS", 5, lambda x, v=pwm: x.chan1_raw == v)
        assert m is not None and m.chan2_raw == 3000 - pwm
        for ch, v in ((1, m.chan1_raw), (2, m.chan2_raw)):
            lo[ch], hi[ch] = min(lo.get(ch, 9999), v), max(hi.get(ch, 0), v)
    for ch in (1, 2):
        for name, value in ((f"RC{ch}_MIN", lo[ch]), (f"RC{ch}_MAX", hi[ch])):
            gcs.mav.param_set_send(1, 1, name.encode(), value, M2.MAV_PARAM_TYPE_INT16)
            assert wait_msg(gcs, "PARAM_VALUE", 5, lambda x, n=name: x.param_id == n).param_value == value
    assert command(gcs, M2.MAV_CMD_PREFLIGHT_CALIBRATION).result == M2.MAV_RESULT_UNSUPPORTED   # the end
    assert (st.sim.params.get("RC1_MIN"), st.sim.params.get("RC1_MAX")) == (1050, 1950)
    assert st.sim.fc.rc.ch_roll.angle(1950) == 4500                # the new range is in use
    # ESC calibration over MAVLink: unsupported, as 4.5.7
    assert command(gcs, M2.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 0, 0, 1).result == M2.MAV_RESULT_UNSUPPORTED
    assert arm_refusal(gcs) is None
    assert command(gcs, M2.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M2.MAV_RESULT_ACCEPTED
    assert command(gcs, M2.MAV_CMD_PREFLIGHT_CALIBRATION, 1).result == M2.MAV_RESULT_FAILED


def test_compass_calibration_finds_the_offsets(st, gcs):
    p = st.sim.params
    for ax, v in zip("XYZ", (120.0, -80.0, 45.0)):        # wrong offsets: the heading is off
        p.set(f"COMPASS_OFS_{ax}", v)
    ack = command(gcs, M2.MAV_CMD_DO_START_MAG_CAL, 0, 1, 1, 0, 0)           # autosave
    assert ack.result == M2.MAV_RESULT_ACCEPTED
    assert arm_refusal(gcs) == "PreArm: Compass calibration running"
    gcs.mav.request_data_stream_send(1, 1, M2.MAV_DATA_STREAM_EXTRA3, 5, 1)

    def tumble(sim):                                      # turned through every attitude by hand
        t = sim.time_us * 1e-6
        sim.plant.place(roll=2 * math.pi * t / 11.0, pitch=0.5 * math.pi * math.sin(2 * math.pi * t / 7.0),
                        yaw=2 * math.pi * t * 1.3)
    hand(st, tumble)
    first = wait_msg(gcs, "MAG_CAL_PROGRESS", 5)
    assert first is not None and first.cal_status == M2.MAG_CAL_RUNNING_STEP_ONE
    report = wait_msg(gcs, "MAG_CAL_REPORT", 60)
    assert report is not None, "no MAG_CAL_REPORT"
    assert report.cal_status == M2.MAG_CAL_SUCCESS and report.autosaved == 1
    assert report.fitness < p.get("COMPASS_CAL_FIT")
    # the raw compass has no hard-iron offset: the calibration puts the offsets back near 0
    assert [p.get(f"COMPASS_OFS_{ax}") for ax in "XYZ"] == pytest.approx([0.0, 0.0, 0.0], abs=3.0)
    assert (report.ofs_x, report.ofs_y, report.ofs_z) == pytest.approx(
        [p.get(f"COMPASS_OFS_{ax}") for ax in "XYZ"], abs=1e-3)
    hold(st, 0.0, 0.0)                                    # put down level; the estimator settles
    assert st.wait_until(lambda s: s.fc.est.healthy, 30)
    for _ in range(10):             # the attitude error settles through the health threshold: it may flicker
        why = arm_refusal(gcs)
        if why != "PreArm: AHRS not healthy":
            break
        st.wait_sim(0.5)
    assert why == "PreArm: Compass calibrated requires reboot"
    assert command(gcs, M2.MAV_CMD_DO_CANCEL_MAG_CAL).result == M2.MAV_RESULT_ACCEPTED
