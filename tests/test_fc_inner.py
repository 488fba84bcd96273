"""Inner flight control: control maths, AC_PID, mixer, thrust linearisation, spool logic,
and a closed attitude loop on the real plant."""

from __future__ import annotations

import math

import pytest

from quad_sitl.fc.attitude import AttitudeControl
from quad_sitl.fc.control_math import (
    input_shaping_angle, input_shaping_ang_vel, inv_sqrt_controller, lowpass_alpha, q_from_euler,
    q_mul, q_rotate, q_to_euler, q_to_rotation_vector, sqrt_controller, thrust_vector_rotation_angles)
from quad_sitl.fc.motors import DesiredSpoolState, MotorsMatrix, SpoolState
from quad_sitl.fc.pid import FLAG_LIMIT, FLAG_RESET, Pid
from quad_sitl.params.store import ParamStore
from quad_sitl.sim.plant import Plant
from quad_sitl.vehicle.loader import load_vehicle

DT = 0.0025


def store(**overrides):
    p = ParamStore()
    for k, v in overrides.items():
        p.set(k, v)
    return p


def spooled(params=None, throttle=0.5, volts=12.6):
    """Armed motors at THROTTLE_UNLIMITED with ``throttle`` in and no RPY input."""
    m = MotorsMatrix(params if params is not None else store())
    m.armed = True
    m.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
    m.set_throttle(throttle)
    m.set_throttle_avg_max(throttle)
    for _ in range(1000):
        m.output(volts, DT)
        if m.spool_state == SpoolState.THROTTLE_UNLIMITED:
            break
    assert m.spool_state == SpoolState.THROTTLE_UNLIMITED
    return m


# --- control maths -------------------------------------------------------------------------
def test_sqrt_controller_linear_and_sqrt_regions():
    p, a = 4.5, 10.0                           # linear up to a/p^2 = 0.4938
    assert sqrt_controller(0.01, p, a, 0.0) == pytest.approx(0.045)
    assert sqrt_controller(-0.3, p, a, 0.0) == pytest.approx(-1.35)
    assert sqrt_controller(1.0, p, a, 0.0) == pytest.approx(math.sqrt(2 * a * (1.0 - a / p**2 / 2)))
    assert sqrt_controller(-1.0, p, a, 0.0) == pytest.approx(-3.88094, abs=1e-5)
    # continuous at the boundary, no limit -> linear, p = 0 -> pure sqrt
    e = a / p**2
    assert sqrt_controller(e * (1 + 1e-9), p, a, 0.0) == pytest.approx(p * e, rel=1e-6)
    assert sqrt_controller(2.0, p, 0.0, 0.0) == pytest.approx(9.0)
    assert sqrt_controller(2.0, 0.0, a, 0.0) == pytest.approx(math.sqrt(40.0))
    # never overshoot in one step: |out| <= |error| / dt
    assert sqrt_controller(0.001, 1000.0, 0.0, DT) == pytest.approx(0.4)
    for out in (0.2, 1.0, 5.0, -3.0):
        assert sqrt_controller(inv_sqrt_controller(out, p, a), p, a, 0.0) == pytest.approx(out)


def test_input_shaping_limits_acceleration_then_decelerates_into_the_target():
    accel = math.radians(1100.0)
    w = input_shaping_angle(math.radians(20), 0.15, accel, 0.0, DT)
    assert w == pytest.approx(accel * DT)                 # first step: pure acceleration limit
    assert input_shaping_ang_vel(0.0, 5.0, 0.0, DT, 0.0) == 5.0
    assert input_shaping_ang_vel(0.0, 5.0, 0.0, DT, 0.5) == pytest.approx(5.0 * DT / 0.5)
    # integrate: the angle reaches the target without overshoot, the rate stays below the
    # sqrt-controller envelope
    ang, w = 0.0, 0.0
    goal = math.radians(20)
    for _ in range(400):
        w = input_shaping_angle(goal - ang, 0.15, accel, w, DT)
        ang += w * DT
        assert ang <= goal + 1e-9
    assert ang == pytest.approx(goal, abs=1e-3)


def test_quaternion_helpers_and_thrust_heading_split():
    q = q_from_euler(0.3, -0.2, 1.0)
    assert q_to_euler(q) == pytest.approx((0.3, -0.2, 1.0))
    assert q_rotate(q_from_euler(0, 0, math.pi / 2), 1, 0, 0) == pytest.approx((0, 1, 0), abs=1e-12)
    # target = body rolled 10 deg and yawed 20 deg: the tilt error is 10 deg about x
    body = q_from_euler(0.0, 0.0, 0.5)
    target = q_mul(body, q_mul(q_from_euler(0.0, 0.0, 0.35), q_from_euler(0.17, 0.0, 0.0)))
    _, ex, ey, ez, lean, terr = thrust_vector_rotation_angles(target, body)
    assert terr == pytest.approx(0.17, abs=1e-9)
    assert math.hypot(ex, ey) == pytest.approx(0.17, abs=1e-9)
    assert ez == pytest.approx(0.35, abs=2e-2)
    assert lean == pytest.approx(0.0, abs=1e-7)
    assert q_to_rotation_vector(q_from_euler(0.2, 0, 0)) == pytest.approx((0.2, 0, 0))


# --- AC_PID ---------------------------------------------------------------------------------
def test_pid_terms_on_known_inputs():
    pid = Pid(kp=0.2, ki=1.0, kd=0.01, ff=0.5, imax=1.0)   # no filters
    out = pid.update_all(1.0, 0.5, 0.01)                     # first call: filters reset
    assert (pid.info.P, pid.info.I, pid.info.D, pid.info.FF) == pytest.approx((0.1, 0.005, 0.0, 0.5))
    assert out == pytest.approx(0.605)
    assert pid.info.flags & FLAG_RESET
    out = pid.update_all(1.0, 0.4, 0.01)                     # error 0.5 -> 0.6: d/dt = 10
    assert (pid.info.P, pid.info.I, pid.info.D) == pytest.approx((0.12, 0.011, 0.1))
    assert out == pytest.approx(0.12 + 0.011 + 0.1 + 0.5)
    assert pid.info.error == pytest.approx(0.6) and pid.info.actual == 0.4
    pid.reset_I()
    assert pid.get_i() == 0.0


def test_pid_anti_windup_and_imax():
    pid = Pid(kp=0.1, ki=2.0, imax=0.3)
    for _ in range(10):
        pid.update_all(1.0, 0.0, 0.01)
    i0 = pid.get_i()
    assert i0 == pytest.approx(0.2)
    for _ in range(10):                                       # limited: error drives I outward
        pid.update_all(1.0, 0.0, 0.01, limit=True)
    assert pid.get_i() == i0 and pid.info.flags & FLAG_LIMIT
    pid.update_all(1.0, 2.0, 0.01, limit=True)                # limited but shrinking: allowed
    assert pid.get_i() == pytest.approx(i0 - 0.02)
    for _ in range(100):
        pid.update_all(1.0, 0.0, 0.01)
    assert pid.get_i() == pytest.approx(0.3)                  # clamped to IMAX


@pytest.mark.parametrize("fc", [5.0, 20.0])
def test_pid_filters_step_and_gain_at_cutoff(fc):
    tau = 1.0 / (2 * math.pi * fc)
    pid = Pid(kp=1.0, filt_t_hz=fc)
    pid.update_all(0.0, 0.0, DT)
    n = round(tau / DT)
    for _ in range(n):
        pid.update_all(1.0, 0.0, DT)
    alpha = DT / (DT + tau)
    assert pid.info.target == pytest.approx(1.0 - (1.0 - alpha) ** n, rel=1e-12)   # discrete LPF
    assert pid.info.target == pytest.approx(1.0 - math.exp(-1.0), abs=0.08)      # ~63 % at tau
    # error filter: a sine at the cut-off comes out at ~1/sqrt(2)
    pid = Pid(kp=1.0, filt_e_hz=fc)
    peak = 0.0
    for k in range(int(2.0 / DT)):
        pid.update_all(math.sin(2 * math.pi * fc * k * DT), 0.0, DT)
        if k * DT > 1.0:
            peak = max(peak, abs(pid.info.P))
    w = 2 * math.pi * fc * DT                     # the discrete filter's exact gain at fc ...
    gain = alpha / abs(1 - (1 - alpha) * complex(math.cos(w), -math.sin(w)))
    assert peak == pytest.approx(gain, abs=0.01)
    assert peak == pytest.approx(1 / math.sqrt(2), abs=0.06)   # ... close to the analogue -3 dB
    assert lowpass_alpha(DT, 0.0) == 1.0


def test_pid_slew_limiter_reduces_gain_on_oscillation():
    pid = Pid(kp=1.0, slew_max=2.0)
    for k in range(int(3.0 / DT)):
        pid.update_all(math.copysign(1.0, math.sin(2 * math.pi * 5 * k * DT)), 0.0, DT)
    assert 0.1 <= pid.info.Dmod < 0.5 and pid.info.slew_rate != 0.0


def test_pid_load_from_params():
    pid = Pid()
    pid.load(store(ATC_RAT_RLL_P=0.2), "ATC_RAT_RLL_")
    assert (pid.kp, pid.ki, pid.kd, pid.imax, pid.filt_t_hz, pid.filt_d_hz) == pytest.approx(
        (0.2, 0.135, 0.0036, 0.5, 20.0, 20.0))


# --- mixer ----------------------------------------------------------------------------------
def test_quad_x_factors_and_test_order():
    m = MotorsMatrix(store())
    assert m.roll_factor == pytest.approx([-0.5, 0.5, 0.5, -0.5])
    assert m.pitch_factor == pytest.approx([0.5, -0.5, 0.5, -0.5])
    assert m.yaw_factor == pytest.approx([0.5, 0.5, -0.5, -0.5])
    assert [m.motor_index_for_test_seq(s) for s in (1, 2, 3, 4)] == [0, 3, 1, 2]
    pwm = m.motor_test(2, 50)
    assert pwm == [1000, 1000, 1000, 1500]


@pytest.mark.parametrize("axis, up", [("roll", (1, 2)), ("pitch", (0, 2)), ("yaw", (0, 1))])
def test_mixer_signs(axis, up):
    """+roll (right wing down): left motors 2, 3 up; +pitch (nose up): front motors 1, 3 up;
    +yaw (nose right): CCW motors 1, 2 up (their reaction torque yaws the frame right)."""
    m = spooled()
    base = m.output(12.6, DT)
    getattr(m, "set_" + axis)(0.1)
    pwm = m.output(12.6, DT)
    down = [i for i in range(4) if i not in up]
    assert all(pwm[i] > base[i] + 5 for i in up)
    assert all(pwm[i] < base[i] - 5 for i in down)
    assert sum(m.thrust_rpyt_out) == pytest.approx(2.0)      # total thrust unchanged
    assert not (m.limit_roll_pitch or m.limit_yaw)


def test_mixer_saturation_sets_limits_and_keeps_the_ratio():
    m = spooled()
    m.set_roll(2.0)
    m.set_pitch(1.0)
    m.output(12.6, DT)
    o = m.thrust_rpyt_out
    assert m.limit_roll_pitch and m.limit_yaw
    assert min(o) >= -1e-9 and max(o) <= 1.0 + 1e-9
    roll_eff = -o[0] + o[1] + o[2] - o[3]
    pitch_eff = o[0] - o[1] + o[2] - o[3]
    assert roll_eff / pitch_eff == pytest.approx(2.0)
    # yaw is squeezed to the room left (at least MOT_YAW_HEADROOM)
    m.set_roll(0.9)
    m.set_pitch(0.0)
    m.set_yaw(1.0)
    m.output(12.6, DT)
    assert m.limit_yaw
    # throttle beyond the ramped maximum
    m.set_roll(0.0)
    m.set_yaw(0.0)
    m.set_throttle(1.2)
    m.output(12.6, DT)
    assert m.limit_throttle_upper


# --- thrust linearisation -----------------------------------------------------------------------
def test_thrust_linearisation_round_trip():
    tl = MotorsMatrix(store())
    e, smin, smax = 0.65, 0.15, 0.95
    for x in [0.0, 0.05, 0.2, 0.38, 0.6, 0.9, 1.0]:
        a = tl.thrust_to_actuator(x)
        c = (a - smin) / (smax - smin)
        assert (1 - e) * c + e * c * c == pytest.approx(x, abs=1e-9)   # plant curve at full battery
        assert tl.actuator_to_thrust(a) == pytest.approx(x, abs=1e-9)


def test_voltage_compensation_raises_output_at_low_voltage():
    p = store(MOT_BAT_VOLT_MAX=12.6, MOT_BAT_VOLT_MIN=9.9)
    full = spooled(p, 0.4, 12.6)
    low = spooled(p, 0.4, 10.5)
    for m, v in ((full, 12.6), (low, 10.5)):
        for _ in range(int(10.0 / DT)):                  # the 0.5 Hz voltage filter settles
            m.output(v, DT)
    assert full.bat_volt_filt == pytest.approx(1.0) and full.lift_max == pytest.approx(1.0)
    r = 10.5 / 12.6
    assert low.bat_volt_filt == pytest.approx(r, abs=1e-3)
    assert low.lift_max == pytest.approx(r * 0.35 + 0.65 * r * r, abs=1e-3)
    assert low.pwm[0] > full.pwm[0] + 40
    # what the FC assumes the motor makes at that voltage equals the thrust asked for:
    # T = (1-e) u + e u^2 with u = throttle * V/Vmax
    x = 0.4
    a = low.thrust_to_actuator(x * low.get_compensation_gain())
    u = (a - 0.15) / 0.8 * low.bat_volt_filt
    assert 0.35 * u + 0.65 * u * u == pytest.approx(x, abs=1e-6)
    # below 0.6 * MAX the compensation saturates
    sag = spooled(p, 0.4, 6.0)
    for _ in range(int(10.0 / DT)):
        sag.output(6.0, DT)
    assert sag.bat_volt_filt == pytest.approx(9.9 / 12.6, abs=1e-3)


# --- spool logic ----------------------------------------------------------------------------------
@pytest.mark.parametrize("spool_time", [0.5, 1.0])
def test_spool_up_timing(spool_time):
    m = MotorsMatrix(store(MOT_SPOOL_TIME=spool_time))
    assert m.output(12.6, DT) == [1000, 1000, 1000, 1000]          # disarmed: MOT_PWM_MIN
    m.armed = True
    m.set_desired_spool_state(DesiredSpoolState.GROUND_IDLE)
    for _ in range(int(2 * spool_time / DT)):
        m.output(12.6, DT)
    assert m.spool_state == SpoolState.GROUND_IDLE
    assert m.pwm == pytest.approx([1100.0] * 4)                    # MOT_SPIN_ARM
    m.set_throttle(0.5)
    m.set_throttle_avg_max(0.5)
    m.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
    ticks = 0
    while m.spool_state != SpoolState.THROTTLE_UNLIMITED:
        m.output(12.6, DT)
        ticks += 1
        assert ticks < 2000
    # spin-up ratio SPIN_ARM/SPIN_MIN -> 1, then thrust max 0 -> throttle, at 1/SPOOL_TIME per s
    expected = ((1.0 - 0.10 / 0.15) + 0.5) * spool_time
    assert ticks * DT == pytest.approx(expected, abs=3 * DT)
    m.set_desired_spool_state(DesiredSpoolState.GROUND_IDLE)
    for _ in range(int(2 * spool_time / DT)):
        m.output(12.6, DT)
    assert m.spool_state == SpoolState.GROUND_IDLE
    m.armed = False
    assert m.output(12.6, DT) == [1000, 1000, 1000, 1000]
    assert m.limit_roll_pitch and m.limit_yaw and m.limit_throttle_lower


def test_hover_learning_and_save_on_disarm():
    p = store(MOT_THST_HOVER=0.35, MOT_HOVER_LEARN=2)
    m = spooled(p, 0.45)
    for _ in range(3000):                                  # 30 s at the FC's 100 Hz calls
        m.output(12.6, DT)
        m.update_throttle_hover(0.01)
    h = m.get_throttle_hover()
    assert 0.35 + 0.9 * 0.1 < h < 0.45
    assert p.get("MOT_THST_HOVER") == pytest.approx(0.35)  # not persisted while flying
    p.set("ATC_RAT_RLL_P", 0.14)                           # unrelated change keeps the learnt value
    m.output(12.6, DT)
    assert m.get_throttle_hover() == h
    assert m.save_learned_hover()
    assert p.get("MOT_THST_HOVER") == pytest.approx(h, abs=1e-5)


# --- attitude controller ---------------------------------------------------------------------------
def test_rate_controller_holds_i_when_motors_are_limited():
    p = store()
    m = MotorsMatrix(p)                                    # disarmed: every limit flag set
    att = AttitudeControl(p, DT, m)
    m.output(12.6, DT)
    att.input_rate_bf_roll_pitch_yaw(1.0, 0.0, 0.0)
    for _ in range(200):
        att.rate_controller_and_output(0.0, 0.0, 0.0, m, 12.6, DT)
    assert att.pid_roll.get_i() == 0.0 and att.rate_target_rad_s[0] > 0.0
    m = spooled(p, 0.5)
    att.motors = m
    for _ in range(200):
        att.rate_controller_and_output(0.0, 0.0, 0.0, m, 12.6, DT)
    assert att.pid_roll.get_i() > 0.0
    att.relax_attitude_controllers()
    assert att.pid_roll.get_i() == 0.0 and att.rate_target_rad_s == (0.0, 0.0, 0.0)


def test_angle_boost_and_throttle_avg_max():
    p = store()
    m = spooled(p, 0.4)
    att = AttitudeControl(p, DT, m)
    att.update_ahrs(q_from_euler(math.radians(30), 0.0, 0.0), (0.0, 0.0, 0.0))
    att.input_euler_angle_roll_pitch_euler_rate_yaw(math.radians(30), 0.0, 0.0)
    att.set_throttle_out(0.4, True, 2.0)
    assert m.get_throttle_in() == pytest.approx(0.4 / math.cos(math.radians(30)))
    assert att.angle_boost == pytest.approx(0.4 / math.cos(math.radians(30)) - 0.4)
    assert att.get_throttle_in() == 0.4
    att.set_throttle_out(0.4, False, 2.0)
    assert m.get_throttle_in() == 0.4 and att.angle_boost == 0.0
    assert m.throttle_avg_max == pytest.approx(max(0.4, 0.4 * 0.5 + m.get_throttle_hover() * 0.5))
    assert att.lean_angle_max_rad() == pytest.approx(math.radians(30))


def test_yaw_error_is_limited_and_large_tilt_error_freezes_yaw():
    p = store()
    att = AttitudeControl(p, DT, spooled(p))
    att.update_ahrs(q_from_euler(0, 0, 0), (0.0, 0.0, 0.3))
    att.input_euler_angle_roll_pitch_yaw(0.0, 0.0, math.radians(90), False)
    assert abs(q_to_euler(att.attitude_target)[2]) <= math.radians(45) + 1e-6
    att.relax_attitude_controllers()
    att.input_euler_angle_roll_pitch_yaw(math.radians(80), 0.0, 0.0, False)
    for _ in range(400):
        att.input_euler_angle_roll_pitch_yaw(math.radians(80), 0.0, 0.0, False)
    assert att.get_att_error_angle_rad() > math.radians(60)
    assert att.rate_target_rad_s[2] == pytest.approx(0.3)   # yaw follows the gyro


# --- closed loop on the plant ----------------------------------------------------------------------
def fly(steps, params, cmd, spool_ticks=400):
    """Run FC inner loop + plant (no effects) from a hover at 10 m; cmd(att, k) each tick."""
    plant = Plant(load_vehicle(), effects=[])
    plant.set_state(pd=-10.0)
    frozen = list(plant.body.state)
    m = MotorsMatrix(params)
    att = AttitudeControl(params, DT, m)
    m.armed = True
    m.set_desired_spool_state(DesiredSpoolState.THROTTLE_UNLIMITED)
    hist = []
    for k in range(-spool_ticks, steps):
        q, g = plant.quaternion, plant.gyro
        pwm = att.rate_controller_and_output(*g, m, plant.battery.voltage_v, DT)
        att.update_ahrs(q, g)
        cmd(att, k)
        att.set_throttle_out(params.get("MOT_THST_HOVER"), True, 2.0)
        plant.set_pwm(pwm)
        for _ in range(3):
            plant.step(DT / 3)
        if k < 0:                                          # hold the vehicle while spooling up
            plant.body.state = list(frozen)
            plant._sync_snapshot()
            att.relax_attitude_controllers()
        else:
            hist.append((k * DT,) + tuple(math.degrees(a) for a in plant.euler()))
    return hist


def test_closed_loop_roll_step_on_the_plant():
    p = store(MOT_THST_HOVER=0.38, MOT_BAT_VOLT_MAX=12.6, MOT_BAT_VOLT_MIN=9.9)
    step = math.radians(20)
    hist = fly(int(1.5 / DT), p, lambda att, k: att.input_euler_angle_roll_pitch_euler_rate_yaw(
        step if k >= 0 else 0.0, 0.0, 0.0))
    t90 = next(t for t, r, _, _ in hist if r >= 18.0)
    peak = max(r for _, r, _, _ in hist)
    assert t90 < 0.5
    assert peak < 20.0 * 1.15
    assert abs(hist[-1][1] - 20.0) < 0.5
    assert max(abs(y) for *_, y in hist) < 2.0
    assert max(abs(pi) for _, _, pi, _ in hist) < 2.0


def test_closed_loop_acro_rate_and_yaw_rate():
    p = store(MOT_THST_HOVER=0.38, MOT_BAT_VOLT_MAX=12.6, MOT_BAT_VOLT_MIN=9.9)
    rate = math.radians(90)
    hist = fly(int(1.0 / DT), p, lambda att, k: att.input_rate_bf_roll_pitch_yaw(
        0.0, rate if 0 <= k < 200 else 0.0, 0.0))
    # 0.5 s at 90 deg/s: about 45 deg of pitch, then held
    assert hist[-1][2] == pytest.approx(45.0, abs=4.0)
    hist = fly(int(2.0 / DT), p, lambda att, k: att.input_euler_angle_roll_pitch_euler_rate_yaw(
        0.0, 0.0, math.radians(30) if k >= 0 else 0.0))
    yaw_rate = (hist[-1][3] - hist[-201][3]) / (200 * DT)
    assert yaw_rate == pytest.approx(30.0, abs=2.0)
