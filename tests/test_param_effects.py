"""The published SERVOn_, INS_, COMPASS_ and BATT_ calibration parameters act, with numbers.

Each test changes one group on a real Simulation (plant, sensors, FC) and measures what moves:
the motor PWMs the plant receives, the IMU and compass readings, the heading, the battery reading.
"""

from __future__ import annotations

import math

import pytest

from quad_sitl.loop import Simulation
from quad_sitl.params.store import ParamStore
from quad_sitl.sim.sensors import ACC_RAW_OFS_M_S2, ACC_RAW_SCALE, rotation_rows


def _sim(**values) -> Simulation:
    p = ParamStore()
    for name, value in values.items():
        p.set(name, value)
    p.set("SIM_ACC1_RND", 0.0)
    p.set("SIM_GYR1_RND", 0.0)
    p.set("SIM_MAG_RND", 0.0)
    return Simulation(params=p, seed=3)


def _motor_test_pwm(sim: Simulation, seq: int) -> list[float]:
    """Spin one motor by the FC's motor test and return what the plant received, per motor."""
    ok, why = sim.fc.motor_test(seq, 30.0, 2.0)
    assert ok, why
    sim.run_for(0.1)
    return list(sim.plant.snap.pwm_us)


def test_servo_function_moves_a_motor_to_another_output():
    """MOT_1 on output 1 by default; SERVO1_FUNCTION 34 / SERVO2_FUNCTION 33 swap motors 1 and 2."""
    base = _motor_test_pwm(_sim(), 1)           # test order 1 = MOT_1 on quad X
    hot = [i for i, p in enumerate(base) if p > 1100]
    assert hot == [0] and base[0] == pytest.approx(1300.0, abs=1)
    swapped = _motor_test_pwm(_sim(SERVO1_FUNCTION=34, SERVO2_FUNCTION=33), 1)
    assert [i for i, p in enumerate(swapped) if p > 1100] == [1]
    assert swapped[1] == base[0] and swapped[0] == base[1] == 1000.0


def test_servo_outputs_pass_through_and_scale_rc():
    sim = _sim(SERVO5_FUNCTION=51, SERVO6_FUNCTION=141, SERVO6_MIN=1000, SERVO6_TRIM=1400, SERVO6_MAX=1800,
               SERVO7_FUNCTION=141, SERVO7_REVERSED=1, SERVO8_FUNCTION=10, SERVO8_TRIM=1234)
    sim.set_rc(1, 1700)
    sim.set_rc(2, 1900)                          # full pitch stick: +4500 on RC2
    sim.run_for(0.05)
    out = sim.fc.servo.outputs_us()
    assert len(out) == 16
    assert out[:4] == [1000, 1000, 1000, 1000]   # disarmed motors at MOT_PWM_MIN
    assert out[4] == 1700                        # RCIN1 passed through unchanged
    assert out[5] == 1800                        # RCIN2 scaled: +4500 -> SERVO6_MAX
    assert out[6] == 1100                        # reversed: -> SERVO7_MIN (default 1100)
    assert out[7] == 1234                        # not emulated (camera trigger): holds TRIM
    assert out[8:] == [0] * 8                    # disabled outputs send no pulses
    sim.set_rc(2, 1500 - 200)                    # RC2 below trim - dz: -> between MIN and TRIM
    sim.run_for(0.01)
    angle = sim.fc.rc.ch_pitch.angle(1300)
    assert angle < 0
    assert sim.fc.servo.outputs_us()[5] == int(1400 - (-angle) * 400 / 4500)


def test_ins_offsets_and_scales_apply_to_the_imu_reading():
    ref = _sim(INS_GYRO_FILTER=0, INS_ACCEL_FILTER=0)
    cal = _sim(INS_GYRO_FILTER=0, INS_ACCEL_FILTER=0, INS_ACCOFFS_Z=0.5, INS_ACCSCAL_Z=1.1,
               INS_ACCOFFS_X=-0.2, INS_GYROFFS_Y=0.01)
    for s in (ref, cal):
        s.run_for(0.2)
    a, b = ref.frame, cal.frame
    # the default calibration (SITL's 0.001 / 1.001) is the inverse of the raw error: the truth
    assert (a.acc_x, a.acc_y, a.acc_z) == pytest.approx(ref.plant.specific_force, abs=1e-12)
    raw = [v / s + o for v, s, o in zip((a.acc_x, a.acc_y, a.acc_z), ACC_RAW_SCALE, ACC_RAW_OFS_M_S2)]
    assert b.acc_z == pytest.approx((raw[2] - 0.5) * 1.1, abs=1e-9)
    assert b.acc_x == pytest.approx((raw[0] + 0.2) * ACC_RAW_SCALE[0], abs=1e-9)
    assert b.gyro_y == pytest.approx(a.gyro_y - 0.01, abs=1e-9)
    assert b.gyro_x == a.gyro_x and b.acc_y == a.acc_y


def test_cleared_accel_calibration_reads_the_raw_error_and_refuses_to_arm():
    """4.5.7 (binary, instance 3): all three INS_ACCOFFS exactly 0 -> 'PreArm: 3D Accel calibration
    needed' under the INS bit of ARMING_CHECK; two of them 0 arms; scales of exactly 1 arm."""
    clear = {f"INS_ACCOFFS_{ax}": 0.0 for ax in "XYZ"} | {f"INS_ACCSCAL_{ax}": 1.0 for ax in "XYZ"}
    sims = {"cal": _sim(), "clear": _sim(**clear), "two": _sim(INS_ACCOFFS_X=0.0, INS_ACCOFFS_Y=0.0),
            "ones": _sim(**{f"INS_ACCSCAL_{ax}": 1.0 for ax in "XYZ"})}
    for s in sims.values():
        while not s.fc.est.healthy and s.fc.time_s < 30.0:
            s.run_for(0.5)
    truth_z = sims["clear"].plant.specific_force[2]
    # uncalibrated, the reading keeps the sensor's error: -9.81 / 1.001 + 0.001 = 9.8 mm/s^2 off
    assert sims["clear"].frame.acc_z - truth_z == pytest.approx(
        truth_z / ACC_RAW_SCALE[2] + ACC_RAW_OFS_M_S2[2] - truth_z, abs=2e-3)
    assert abs(sims["clear"].frame.acc_z - truth_z) > 8e-3
    assert sims["cal"].frame.acc_z == pytest.approx(sims["cal"].plant.specific_force[2], abs=2e-3)
    assert sims["clear"].fc.arm(method="mavlink") == (False, "PreArm: 3D Accel calibration needed")
    for name in ("cal", "two", "ones"):
        assert sims[name].fc.arm(method="mavlink") == (True, ""), name
    sims["clear"].params.set("ARMING_CHECK", 64)         # RC only: the INS check is not asked for
    assert sims["clear"].fc.arm(method="mavlink") == (True, "")


def test_compass_calibration_applies_to_the_reading_and_the_heading():
    ref = _sim()
    ofs = _sim(COMPASS_OFS_X=100.0, COMPASS_OFS_Y=-50.0, COMPASS_SCALE=1.2, COMPASS_DIA_Z=0.9)
    rot = _sim(COMPASS_ORIENT=2)                 # told the compass is yawed 90 deg: it is not
    for s in (ref, ofs, rot):
        s.run_for(3.0)
    r = ref.sensors.mag_raw_g
    assert (ref.frame.mag_x, ref.frame.mag_y, ref.frame.mag_z) == r
    assert ofs.frame.mag_x == pytest.approx((r[0] + 0.1) * 1.2, abs=1e-12)
    assert ofs.frame.mag_y == pytest.approx((r[1] - 0.05) * 1.2, abs=1e-12)
    assert ofs.frame.mag_z == pytest.approx(r[2] * 1.2 * 0.9, abs=1e-12)
    assert (rot.frame.mag_x, rot.frame.mag_y) == pytest.approx((-r[1], r[0]), abs=1e-12)
    # the estimator's heading follows the mis-set orientation (the compass yaw pulls it round)
    rot.run_for(20.0)
    ref.run_for(20.0)
    dyaw = math.degrees((rot.fc.est.yaw - ref.fc.est.yaw + math.pi) % (2 * math.pi) - math.pi)
    assert abs(dyaw) > 45.0
    no_mag = _sim(COMPASS_ENABLE=0)
    no_mag.run_for(0.1)
    assert (no_mag.frame.mag_x, no_mag.frame.mag_y, no_mag.frame.mag_z) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("code", range(16))
def test_rotation_rows_are_proper_rotations(code):
    m = rotation_rows(code)
    for i in range(3):
        for j in range(3):
            dot = sum(m[i][k] * m[j][k] for k in range(3))
            assert dot == pytest.approx(1.0 if i == j else 0.0, abs=1e-12)
    det = (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
           + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))
    assert det == pytest.approx(1.0, abs=1e-12)
    # ArduPilot's ROTATION_YAW_90 maps (x, y, z) to (-y, x, z); ROLL_180 to (x, -y, -z)
    if code == 2:
        assert m == ((0, -1, 0.0), (1, 0, 0.0), (0.0, 0.0, 1.0))
    if code == 8:
        assert m == ((1, 0, 0.0), (0, -1.0, 0.0), (0.0, 0.0, -1.0))


def test_battery_monitor_calibration():
    ref = _sim()
    cal = _sim(BATT_VOLT_MULT=11.11, BATT_AMP_OFFSET=0.1, BATT_AMP_PERVLT=20.0)
    for s in (ref, cal):
        s.run_for(0.5)
    assert cal.frame.batt_voltage_v == pytest.approx(ref.frame.batt_voltage_v * 1.1, rel=1e-9)
    assert cal.frame.batt_current_a == pytest.approx((ref.frame.batt_current_a / 17.0 - 0.1) * 20.0, rel=1e-9)
