"""Attitude and rate control with the behaviour of ArduPilot AC_AttitudeControl(_Multi).

Order per 400 Hz tick, as ArduCopter's fast loop:
  1.+2. ``rate_controller_and_output(gyro_x, gyro_y, gyro_z, motors, volts, dt)``: three AC_PID
     rate loops on the body-rate target of the previous attitude step, then the motors' output
     stage on their results (AP_MotorsMulticopter::output), in one compiled call
  3. ``update_ahrs(att_q, gyro)`` then the flight mode calls an ``input_*`` function
     (which runs ``attitude_controller_run_quat``) and ``set_throttle_out``.

Frames: ``att_q`` is the estimator's body->NED quaternion (w, x, y, z); rates are body FRD
rad/s. ATC_* accelerations are cdeg/s^2, ATC_RATE_*_MAX deg/s, ANGLE_MAX cdeg.

The numeric state (attitude target, feed-forward rate targets, gains; the rate PIDs) lives in
two float64 arrays that the compiled kernels of ``attitude_kernel`` and ``pid_kernel`` update
in place, one kernel call per entry point (every input_*, the rate controller, the per-tick
resets); the attributes other code reads each tick (``_euler_target``, ``_ang_vel_body``, the
PID infos, ...) are plain Python values refreshed from the kernels' results. The mode-change
resets (relax_attitude_controllers, reset_target_and_rate) are Python on the same arrays.
"""

from __future__ import annotations

import math

from mavlink_defs.params import group
from quad_sitl.fc import attitude_kernel as ak
from quad_sitl.fc import pid_kernel as pk
from quad_sitl.fc import telemetry as T
from quad_sitl.fc.control_math import (Q_IDENTITY, RAD2DEG, ang_vel_to_euler_rate, inv_sqrt_controller,
                                     lowpass_alpha, q_from_rotation_vector, q_mul, q_normalize, q_to_euler)
from quad_sitl.fc.pid import Pid

_rad = math.radians
_hypot = math.hypot
ACCEL_RP_CONTROLLER_MIN = _rad(40.0)    # AC_ATTITUDE_ACCEL_RP_CONTROLLER_MIN_RADSS
ACCEL_RP_CONTROLLER_MAX = _rad(720.0)
ACCEL_Y_CONTROLLER_MIN = _rad(10.0)
ACCEL_Y_CONTROLLER_MAX = _rad(120.0)
YAW_MAX_ERROR_ANGLE = _rad(45.0)        # AC_ATTITUDE_YAW_MAX_ERROR_ANGLE_RAD
ANGLE_LIMIT_MIN = _rad(10.0)            # AC_ATTITUDE_CONTROL_ANGLE_LIMIT_MIN (copter)
THR_MIX_CEIL = 5.0                      # AC_ATTITUDE_CONTROL_MAX
RATE_RELAX_TC = 0.16                    # AC_ATTITUDE_RATE_RELAX_TC

PARAM_GROUP = group("ATC_", "ANGLE_MAX")     # what _refresh reads


class _Vec:
    """n floats of the attitude kernel state as a tuple attribute (Python floats both ways)."""

    def __init__(self, offset: int, n: int):
        self.k, self.n = offset, n

    def __get__(self, obj, cls=None):
        return self if obj is None else pk.read(obj._s, self.k, self.n)

    def __set__(self, obj, value):
        k = self.k
        obj._s[k:k + self.n] = [float(v) for v in value]


class _Scalar:
    """One float of a kernel state (``state`` names the array attribute)."""

    def __init__(self, offset: int, state: str = "_s", kind=float):
        self.k, self.state, self.kind = offset, state, kind

    def __get__(self, obj, cls=None):
        return self if obj is None else self.kind(getattr(obj, self.state)[self.k])

    def __set__(self, obj, value):
        getattr(obj, self.state)[self.k] = float(value)


class AttitudeControl:
    # CPython 3.11 keeps more than 30 instance attributes in a plain dict (slower loads and
    # stores); the attributes set in __init__ are slots. __dict__ stays for anything else.
    __slots__ = ("params", "_dt", "motors", "pid_roll", "pid_pitch", "pid_yaw", "_s", "_rate_s",
                 "_euler_target", "_ang_vel_body", "_att_body", "_gyro",
                 "_thrust_angle", "_thrust_error_angle", "_feedforward_scalar", "_throttle_in", "angle_boost",
                 "_throttle_rpy_mix", "_throttle_rpy_mix_desired", "_althold_lean_angle_max",
                 "_landed_gain_ratio", "_landed_scale_key", "ang_p",
                 "accel_max", "rate_max", "rate_ff_enabled", "input_tc", "slew_yaw_rads", "angle_limit_tc",
                 "thr_mix", "angle_boost_enabled", "land_mult", "angle_max_rad", "_sqrt_lim",
                 "_heading_error_max", "__dict__")

    # the kernel state, as attributes for the Python paths
    _att_target = _Vec(ak.ATT_TARGET, 4)
    _euler_rate_target = _Vec(ak.EULER_RATE_TARGET, 3)
    _ang_vel_target = _Vec(ak.ANG_VEL_TARGET, 3)    # feed-forward rate, target frame
    _att_ang_error = _Vec(ak.ATT_ERROR, 4)
    _angle_p_scale = _Vec(ak.ANGLE_P_SCALE, 3)
    rate_y_tc = _Scalar(ak.RATE_Y_TC)   # yaw rate shaping time constant (PILOT_Y_RATE_TC / ACRO_Y_RATE_TC)
    rate_rp_tc = _Scalar(ak.RATE_RP_TC)  # ACRO roll/pitch rate shaping time constant (set by the mode)
    use_sqrt_controller = _Scalar(ak.USE_SQRT, kind=bool)

    def __init__(self, params, dt: float = 0.0025, motors=None):
        self.params = params
        self.motors = motors
        self._s = pk.new_state(ak.STATE_SIZE)
        self._rate_s = rs = pk.new_state(pk.RATE_STATE_SIZE)
        self.dt = dt
        self.pid_roll, self.pid_pitch, self.pid_yaw = (
            Pid(rs, b, pk.RATE_INFO + i * pk.INFO_SIZE) for i, b in enumerate(pk.RATE_PID_BASES))
        self.use_sqrt_controller = True
        self._att_target = Q_IDENTITY
        self._euler_target = (0.0, 0.0, 0.0)
        self._ang_vel_body = (0.0, 0.0, 0.0)      # rate-controller target, body frame
        self._att_ang_error = Q_IDENTITY
        self._att_body = Q_IDENTITY
        self._gyro = (0.0, 0.0, 0.0)
        self._thrust_angle = self._thrust_error_angle = 0.0
        self._feedforward_scalar = 1.0
        self._throttle_in = 0.0
        self.angle_boost = 0.0
        self._throttle_rpy_mix = self._throttle_rpy_mix_desired = 0.5
        self._althold_lean_angle_max = 0.0
        self._landed_gain_ratio = 0.0
        self._landed_scale_key = None            # (ratio, land_mult) the scales were made from
        self._pd_scale = self._angle_p_scale = (1.0, 1.0, 1.0)
        self.rate_rp_tc = self.rate_y_tc = 0.0
        self._refresh()
        params.subscribe_group(PARAM_GROUP, self._refresh)

    @property
    def dt(self) -> float:
        return self._dt

    @dt.setter
    def dt(self, value: float) -> None:
        self._dt = value
        self._s[ak.DT] = self._rate_s[pk.RATE_DT] = value

    @property
    def _pd_scale(self):
        return pk.read(self._rate_s, pk.RATE_PD_SCALE, 3)

    @_pd_scale.setter
    def _pd_scale(self, value):
        self._rate_s[pk.RATE_PD_SCALE:pk.RATE_PD_SCALE + 3] = [float(v) for v in value]

    # --- parameters ------------------------------------------------------------------------------
    def _p(self, name):
        return float(self.params.get(name))

    def _refresh(self):
        p = self._p
        self.ang_p = (p("ATC_ANG_RLL_P"), p("ATC_ANG_PIT_P"), p("ATC_ANG_YAW_P"))
        self.accel_max = (_rad(p("ATC_ACCEL_R_MAX") * 0.01), _rad(p("ATC_ACCEL_P_MAX") * 0.01),
                          _rad(p("ATC_ACCEL_Y_MAX") * 0.01))
        self.rate_max = (_rad(p("ATC_RATE_R_MAX")), _rad(p("ATC_RATE_P_MAX")), _rad(p("ATC_RATE_Y_MAX")))
        self.rate_ff_enabled = bool(p("ATC_RATE_FF_ENAB"))
        self.input_tc = p("ATC_INPUT_TC")
        self.slew_yaw_rads = _rad(p("ATC_SLEW_YAW") * 0.01)
        if self.rate_max[2] > 0.0:
            self.slew_yaw_rads = min(self.slew_yaw_rads, self.rate_max[2])
        self.angle_limit_tc = p("ATC_ANG_LIM_TC")
        self.thr_mix = (p("ATC_THR_MIX_MIN"), p("ATC_THR_MIX_MAX"), p("ATC_THR_MIX_MAN"))
        self.angle_boost_enabled = bool(p("ATC_ANGLE_BOOST"))
        self.land_mult = (p("ATC_LAND_R_MULT"), p("ATC_LAND_P_MULT"), p("ATC_LAND_Y_MULT"))
        self.angle_max_rad = _rad(p("ANGLE_MAX") * 0.01)
        self._landed_scale_key = None
        for pid, prefix in ((self.pid_roll, "ATC_RAT_RLL_"), (self.pid_pitch, "ATC_RAT_PIT_"),
                            (self.pid_yaw, "ATC_RAT_YAW_")):
            pid.load(self.params, prefix)
        self._apply_gains()

    def _apply_gains(self) -> None:
        """The kernel's copy of the angle gains and what follows from them and the yaw rate P."""
        ar, ap, ay = self.accel_max
        self._sqrt_lim = (min(max(ar * 0.5, ACCEL_RP_CONTROLLER_MIN), ACCEL_RP_CONTROLLER_MAX),
                          min(max(ap * 0.5, ACCEL_RP_CONTROLLER_MIN), ACCEL_RP_CONTROLLER_MAX),
                          min(max(ay * 0.5, ACCEL_Y_CONTROLLER_MIN), ACCEL_Y_CONTROLLER_MAX))
        # largest heading error the yaw loop may act on (saturation of the rate loop at zero rate)
        kp_yaw = self.pid_yaw.kp
        self._heading_error_max = None
        if kp_yaw != 0.0 and self.ang_p[2] != 0.0:
            self._heading_error_max = min(inv_sqrt_controller(1.0 / kp_yaw, self.ang_p[2], self._sqrt_lim[2]),
                                          YAW_MAX_ERROR_ANGLE)
        s = self._s
        for k, v in ((ak.ANG_P, self.ang_p), (ak.ACCEL_MAX, self.accel_max), (ak.RATE_MAX, self.rate_max),
                     (ak.SQRT_LIM, self._sqrt_lim)):
            s[k:k + 3] = [float(x) for x in v]
        s[ak.RATE_FF] = 1.0 if self.rate_ff_enabled else 0.0
        s[ak.INPUT_TC] = self.input_tc
        s[ak.SLEW_YAW] = self.slew_yaw_rads
        s[ak.ANGLE_LIMIT_TC] = self.angle_limit_tc
        s[ak.ANGLE_BOOST] = 1.0 if self.angle_boost_enabled else 0.0
        hmax = self._heading_error_max
        s[ak.HAS_HEADING_ERROR_MAX] = 0.0 if hmax is None else 1.0
        s[ak.HEADING_ERROR_MAX] = 0.0 if hmax is None else float(hmax)

    # --- AUTOTUNE's handles (AC_AttitudeControl's setters that AC_AutoTune uses) -----------------
    def rate_pid(self, axis: int) -> Pid:
        """The rate PID of axis 0 roll, 1 pitch, 2 yaw; its gains may be set in flight."""
        return (self.pid_roll, self.pid_pitch, self.pid_yaw)[axis]

    def set_angle_p(self, axis: int, kp: float) -> None:
        """ATC_ANG_*_P of one axis, in flight, without touching the parameter."""
        if self.ang_p[axis] == kp:
            return
        gains = list(self.ang_p)
        gains[axis] = float(kp)
        self.ang_p = tuple(gains)
        self._apply_gains()

    def set_accel_max_cdss(self, axis: int, accel_cdss: float) -> None:
        """ATC_ACCEL_*_MAX of one axis (cdeg/s^2), in flight, without touching the parameter."""
        value = _rad(float(accel_cdss) * 0.01)
        if self.accel_max[axis] == value:
            return
        accel = list(self.accel_max)
        accel[axis] = value
        self.accel_max = tuple(accel)
        self._apply_gains()

    def set_rate_ff_enabled(self, enabled: bool) -> None:
        self.rate_ff_enabled = bool(enabled)
        self._s[ak.RATE_FF] = 1.0 if enabled else 0.0

    def max_rate_step_bf(self, axis: int) -> float:
        """rad/s: the largest body-rate step the rate loop answers without saturating
        (AC_AttitudeControl::max_rate_step_bf_*: hover throttle x 2 over the P+D gain)."""
        pid, dt = self.rate_pid(axis), self._dt
        alpha = min(lowpass_alpha(dt, pid.filt_e_hz), lowpass_alpha(dt, pid.filt_d_hz))
        rem = 1.0 - alpha
        thr_hover = min(max(self.motors.get_throttle_hover(), 0.1), 0.5)
        return 2.0 * thr_hover / ((rem * rem * rem * alpha * pid.kd) / dt + pid.kp)

    def max_angle_step_bf(self, axis: int) -> float:
        """rad: ``max_rate_step_bf`` over the angle P."""
        return self.max_rate_step_bf(axis) / self.ang_p[axis]

    def set_rate_bf_target(self, axis: int, rate_rad_s: float) -> None:
        """Override one axis of the body-rate target after the mode's input (rate_bf_*_target)."""
        target = list(self._ang_vel_body)
        target[axis] = float(rate_rad_s)
        self._ang_vel_body = tuple(target)

    def input_angle_step_bf_roll_pitch_yaw(self, roll_rad: float, pitch_rad: float, yaw_rad: float) -> None:
        """Rotate the attitude target by a body-frame step, no feed-forward, then run the
        attitude controller (input_angle_step_bf_roll_pitch_yaw)."""
        q = q_normalize(q_mul(self._att_target, q_from_rotation_vector(roll_rad, pitch_rad, yaw_rad)))
        self._att_target = q
        self._euler_target = q_to_euler(q)
        self._euler_rate_target = self._ang_vel_target = (0.0, 0.0, 0.0)
        self.attitude_controller_run_quat()

    # --- estimator input ----------------------------------------------------------------------------
    def update_ahrs(self, att_q, gyro) -> None:
        """Latest body->NED attitude quaternion and bias-corrected gyro (rad/s)."""
        self._att_body = tuple(att_q)
        self._gyro = tuple(gyro)

    def update_ahrs_from(self, est) -> None:
        """``update_ahrs`` from the estimator's quaternion and bias-corrected gyro."""
        self._att_body = (est.q0, est.q1, est.q2, est.q3)
        self._gyro = (est.gyro_x, est.gyro_y, est.gyro_z)

    # --- input shaping (the mode's requests) ---------------------------------------------------------
    def _take(self, r) -> None:
        """The results of an input kernel: Euler target, body-rate target, thrust angles, ff scalar."""
        self._euler_target = r[:3]
        self._ang_vel_body = r[3:6]
        self._thrust_angle, self._thrust_error_angle, self._feedforward_scalar = r[6:]

    def input_euler_angle_roll_pitch_euler_rate_yaw(self, roll_rad: float, pitch_rad: float,
                                                    yaw_rate_rad_s: float) -> None:
        """STABILIZE / ALT_HOLD: lean angles (rad) and an earth-frame yaw rate (rad/s)."""
        b0, b1, b2, b3 = self._att_body
        r = ak.euler_angle_euler_rate_yaw(self._s, roll_rad, pitch_rad, yaw_rate_rad_s, b0, b1, b2, b3,
                                          self._gyro[2])
        self._euler_target = r[:3]                  # self._take(r), written out (400 Hz)
        self._ang_vel_body = r[3:6]
        self._thrust_angle, self._thrust_error_angle, self._feedforward_scalar = r[6:]

    def input_euler_angle_roll_pitch_yaw(self, roll_rad: float, pitch_rad: float, yaw_rad: float,
                                         slew_yaw: bool = False) -> None:
        """Absolute attitude request (rad); ``slew_yaw`` limits the yaw rate to ATC_SLEW_YAW."""
        b0, b1, b2, b3 = self._att_body
        self._take(ak.euler_angle_yaw(self._s, roll_rad, pitch_rad, yaw_rad, bool(slew_yaw), b0, b1, b2, b3,
                                      self._gyro[2]))

    def input_rate_bf_roll_pitch_yaw(self, p_rad_s: float, q_rad_s: float, r_rad_s: float) -> None:
        """ACRO: body-frame rate request (rad/s), with the attitude target integrated."""
        b0, b1, b2, b3 = self._att_body
        self._take(ak.rate_bf(self._s, p_rad_s, q_rad_s, r_rad_s, b0, b1, b2, b3, self._gyro[2]))

    # --- the attitude (angle) controller -----------------------------------------------------------------
    def attitude_controller_run_quat(self, att_q=None, gyro=None) -> None:
        """Target vs current attitude -> body-rate target (``rate_target_rad_s``)."""
        if att_q is not None:
            self.update_ahrs(att_q, gyro if gyro is not None else self._gyro)
        b0, b1, b2, b3 = self._att_body
        r = ak.run_quat(self._s, b0, b1, b2, b3, self._gyro[2])
        self._ang_vel_body = r[:3]
        self._thrust_angle, self._thrust_error_angle, self._feedforward_scalar = r[3:]

    # --- the rate controller ---------------------------------------------------------------------------
    def rate_controller_and_output(self, gyro_x: float, gyro_y: float, gyro_z: float, motors, batt_voltage_v: float,
                                   dt: float) -> list:
        """Body-rate PIDs -> mixer -> PWM (``motors.output_from_rate_pids``, one compiled call); I
        held when the mixer saturates. Returns the 4 motor PWM values."""
        mix = self._throttle_rpy_mix
        if mix != self._throttle_rpy_mix_desired or not 0.1 <= mix <= THR_MIX_CEIL:  # else a no-op
            self.update_throttle_rpy_mix(motors)
        tx, ty, tz = self._ang_vel_body
        pwm = motors.output_from_rate_pids(self._rate_s, tx, ty, tz, gyro_x, gyro_y, gyro_z,
                                           self._feedforward_scalar, batt_voltage_v, dt)
        self._gyro = (gyro_x, gyro_y, gyro_z)
        return pwm

    def update_throttle_rpy_mix(self, motors=None) -> None:
        m = motors if motors is not None else self.motors
        mix, want, dt = self._throttle_rpy_mix, self._throttle_rpy_mix_desired, self._dt
        # min()/max() written out as comparisons (same results, incl. ties) in the 400 Hz path
        if mix < want:
            step, d = 2.0 * dt, want - mix
            mix += d if d < step else step
        elif mix > want:
            step, d = 0.5 * dt, mix - want
            mix -= d if d < step else step
            hover, thr_in = m.get_throttle_hover(), m.get_throttle()
            thr_out = m.get_throttle_out()
            thr_out = thr_in if thr_in > thr_out else thr_out
            if thr_out < hover:
                used = (thr_out - thr_in) / (hover - thr_in)
            else:
                used = thr_out / hover
            used = want if want > used else used
            mix = used if used < mix else mix
        mix = mix if mix < THR_MIX_CEIL else THR_MIX_CEIL
        self._throttle_rpy_mix = mix if mix > 0.1 else 0.1

    def set_throttle_mix_min(self) -> None:
        self._throttle_rpy_mix_desired = self.thr_mix[0]

    def set_throttle_mix_man(self) -> None:
        self._throttle_rpy_mix_desired = self.thr_mix[2]

    def set_throttle_mix_max(self, ratio: float = 1.0) -> None:
        ratio = ratio if ratio < 1.0 else 1.0           # max(0, min(1, ratio)), every tick
        ratio = ratio if ratio > 0.0 else 0.0
        self._throttle_rpy_mix_desired = (1.0 - ratio) * self.thr_mix[0] + ratio * self.thr_mix[1]

    def set_throttle_mix_value(self, value: float) -> None:
        self._throttle_rpy_mix_desired = self._throttle_rpy_mix = value

    def get_throttle_mix(self) -> float:
        return self._throttle_rpy_mix

    def is_throttle_mix_min(self) -> bool:
        return self._throttle_rpy_mix < 1.25 * self.thr_mix[0]

    # --- throttle ---------------------------------------------------------------------------------
    def set_throttle_out(self, throttle: float, apply_angle_boost: bool, filt_cutoff_hz: float,
                         motors=None) -> None:
        """Throttle (0..1) to the motors, with angle boost; updates the alt-hold lean limit and
        the motors' throttle_avg_max (attitude_kernel.throttle_out)."""
        m = motors if motors is not None else self.motors
        self._throttle_in = throttle
        _, b1, b2, _ = self._att_body
        self._althold_lean_angle_max, self.angle_boost, thr, avg_max = ak.throttle_out(
            self._s, float(throttle), bool(apply_angle_boost), m.get_throttle_thrust_max(), m.get_throttle_hover(),
            self._throttle_rpy_mix, self._althold_lean_angle_max, b1, b2, self._thrust_angle)
        m.set_throttle_inputs(thr, avg_max, filt_cutoff_hz)

    def get_althold_lean_angle_max_rad(self) -> float:
        return max(self._althold_lean_angle_max, ANGLE_LIMIT_MIN)

    def get_throttle_in(self) -> float:
        return self._throttle_in

    @property
    def kernel_state(self):
        """The attitude kernel's state (attitude_kernel's layout: gains, shaping limits,
        targets), for kernels that predict this controller's response (loiter_kernel)."""
        return self._s

    def lean_angle_max_rad(self) -> float:
        return self.angle_max_rad

    # --- resets ----------------------------------------------------------------------------------------
    def relax_attitude_controllers(self) -> None:
        """Target = current attitude and rate, rate PID filters and I terms reset."""
        self._att_target = self._att_body
        self._euler_target = q_to_euler(self._att_target)
        self._att_ang_error = Q_IDENTITY
        self._ang_vel_target = self._gyro
        er = ang_vel_to_euler_rate(self._euler_target[0], self._euler_target[1], *self._gyro)
        self._euler_rate_target = er if er is not None else (0.0, 0.0, 0.0)
        self._thrust_error_angle = 0.0
        for pid in (self.pid_roll, self.pid_pitch, self.pid_yaw):
            pid.reset_filter()
        self.reset_rate_controller_I_terms()
        self._ang_vel_body = self._gyro

    def reset_rate_controller_I_terms(self) -> None:
        pk.reset_rate_integrators(self._rate_s)         # pid.reset_I() for the three

    def reset_rate_controller_I_terms_smoothly(self) -> None:
        # pid.relax_integrator(0.0, dt, RATE_RELAX_TC) for the three
        pk.relax_rate_integrators(self._rate_s, 0.0, self._dt, RATE_RELAX_TC)

    def reset_target_and_rate(self, reset_rate: bool = True) -> None:
        self._att_target = self._att_body
        self._euler_target = q_to_euler(self._att_target)
        if reset_rate:
            self._ang_vel_target = self._euler_rate_target = (0.0, 0.0, 0.0)

    def reset_yaw_target_and_rate(self, reset_rate: bool = True) -> None:
        """Yaw target = current heading (keeps the lean target); yaw rate target zeroed."""
        b0, b1, b2, b3 = self._att_body
        r, p, y = self._euler_target
        ak.reset_yaw(self._s, b0, b1, b2, b3, r, p, y, bool(reset_rate))

    def landed_gain_reduction(self, landed: bool) -> None:
        """Blend the rate PD and angle P gains towards ATC_LAND_*_MULT while landed."""
        if not landed and self._landed_gain_ratio == 0.0 and self._landed_scale_key is not None:
            return                                  # in flight: the ratio stays 0, scales as made
        tc = self.input_tc
        if tc > 0.0:
            step = self._dt / (2.0 * tc)
            r = self._landed_gain_ratio + step if landed else self._landed_gain_ratio - step
            r = r if r < 1.0 else 1.0
            self._landed_gain_ratio = g = r if r > 0.0 else 0.0
        else:
            self._landed_gain_ratio = g = 1.0 if landed else 0.0
        # the scales only change with the ratio (0 all flight long) or ATC_LAND_*_MULT
        mult = self.land_mult
        key = self._landed_scale_key
        if key is None or key[0] != g or key[1] is not mult:
            self._landed_scale_key = (g, mult)
            s = tuple(1.0 - g + m * g for m in mult)
            self._pd_scale = self._angle_p_scale = s

    # --- read-outs --------------------------------------------------------------------------------------
    @property
    def rate_target_rad_s(self):
        """Body-rate target (x, y, z) rad/s fed to the rate PIDs."""
        return self._ang_vel_body

    @property
    def attitude_target(self):
        return self._att_target

    def get_att_target_euler_rad(self):
        return self._euler_target

    def get_att_error_angle_rad(self) -> float:
        return self._thrust_error_angle

    def get_thrust_angle_rad(self) -> float:
        return self._thrust_angle

    @property
    def euler_rate_target(self):
        return self._euler_rate_target

    def target_lean_and_error_deg(self):
        """(lean of the attitude target, attitude error) deg: the land detector's, the throttle
        mix's and the crash check's inputs, the same for the rest of the tick."""
        r, p, _ = self._euler_target
        return _hypot(r, p) * RAD2DEG, self._thrust_error_angle * RAD2DEG

    def fill_telemetry(self, values) -> None:
        """ATT's desired angles (deg) into the telemetry array (fc/telemetry.py)."""
        r, p, y = self._euler_target
        values[T.DES_ROLL_DEG], values[T.DES_PITCH_DEG] = r * RAD2DEG, p * RAD2DEG
        values[T.DES_YAW_DEG] = y * RAD2DEG % 360.0

    throttle_in = property(lambda self: self._throttle_in)     # CTUN.ThI

