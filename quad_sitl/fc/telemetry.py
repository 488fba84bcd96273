"""The flight controller's telemetry for the logger and MAVLink (docs/ARCHITECTURE.md).

The 400 Hz values (ATT's desired angles, RATE's targets, outputs and throttle, the desired
vertical acceleration) live in one flat float64 array, ``Telemetry.values`` (indices below),
which the code that computes them writes: the rate-and-output kernel (targets, outputs,
throttle) and, for the values that are Python floats, the components' ``fill_telemetry``. The
flight logger's pack kernel reads the array as it is. The slower values (CTUN, MOTB: 10 Hz)
are read from their owners when asked; every value reads as a Python float.
"""

from __future__ import annotations

from quad_sitl import jit

# the array: index per 400 Hz value
FAST = ("des_roll_deg", "des_pitch_deg", "des_yaw_deg", "rate_tar_x", "rate_tar_y", "rate_tar_z",
        "rate_out_x", "rate_out_y", "rate_out_z", "acc_z_des", "thr_out", "baro_alt_m")
(DES_ROLL_DEG, DES_PITCH_DEG, DES_YAW_DEG, RATE_TAR_X, RATE_TAR_Y, RATE_TAR_Z,
 RATE_OUT_X, RATE_OUT_Y, RATE_OUT_Z, ACC_Z_DES, THR_OUT, BARO_ALT_M) = range(len(FAST))
SIZE = len(FAST)

new_values = jit.new_state


@jit.helper
def put_rate_loop(tel, target_x, target_y, target_z, out_x, out_y, out_z, thr_out):
    """What the rate PIDs and the motors' output stage computed this tick (rad/s, -1..1, 0..1)."""
    tel[RATE_TAR_X], tel[RATE_TAR_Y], tel[RATE_TAR_Z] = target_x, target_y, target_z
    tel[RATE_OUT_X], tel[RATE_OUT_Y], tel[RATE_OUT_Z] = out_x, out_y, out_z
    tel[THR_OUT] = thr_out


class _Fast:
    def __init__(self, k: int):
        self.k = k

    def __get__(self, obj, cls=None):
        return self if obj is None else float(obj.values[self.k])


class Telemetry:
    """The FC's telemetry: ``values`` (the 400 Hz array), the four PID infos (views of their
    kernel blocks) and, read from the attitude controller, the motors, the Z controller and the
    estimator when asked: CTUN's throttle and altitudes, MOTB's values, the measured vertical
    acceleration."""

    # every value, in the order the golden trace (tests/test_fc_golden.py) hashes them
    FIELDS = ("des_roll_deg", "des_pitch_deg", "des_yaw_deg",
              "rate_tar_x", "rate_tar_y", "rate_tar_z", "rate_out_x", "rate_out_y", "rate_out_z",
              "acc_z_des", "acc_z", "thr_out",
              "thr_in", "angle_boost", "thr_hover", "des_alt_m", "alt_m", "baro_alt_m",
              "des_climb_m_s", "climb_m_s", "target_alt_m",
              "lift_max", "bat_volt_filt_v", "th_limit", "thr_av_max", "thr_out_motors", "fail_flags")
    __slots__ = ("values", "pid_roll", "pid_pitch", "pid_yaw", "pid_accz", "_attitude", "_motors", "_pos_z",
                 "_est")

    def __init__(self, attitude, motors, pos_z, est):
        self.values = new_values(SIZE)
        self._attitude, self._motors, self._pos_z, self._est = attitude, motors, pos_z, est
        self.pid_roll, self.pid_pitch, self.pid_yaw = (attitude.pid_roll.info, attitude.pid_pitch.info,
                                                       attitude.pid_yaw.info)
        self.pid_accz = pos_z.accel_pid.info

    des_roll_deg, des_pitch_deg, des_yaw_deg = _Fast(DES_ROLL_DEG), _Fast(DES_PITCH_DEG), _Fast(DES_YAW_DEG)
    rate_tar_x, rate_tar_y, rate_tar_z = _Fast(RATE_TAR_X), _Fast(RATE_TAR_Y), _Fast(RATE_TAR_Z)
    rate_out_x, rate_out_y, rate_out_z = _Fast(RATE_OUT_X), _Fast(RATE_OUT_Y), _Fast(RATE_OUT_Z)
    acc_z_des, thr_out, baro_alt_m = _Fast(ACC_Z_DES), _Fast(THR_OUT), _Fast(BARO_ALT_M)
    # RATE.A: the measured vertical acceleration, up (m/s/s)
    acc_z = property(lambda self: -self._est.accel_ef_z)
    alt_m = property(lambda self: self._est.alt_m)
    climb_m_s = property(lambda self: self._est.climb_m_s)
    # CTUN
    thr_in = property(lambda self: self._attitude.throttle_in)
    angle_boost = property(lambda self: self._attitude.angle_boost)
    thr_hover = property(lambda self: self._motors.get_throttle_hover())
    des_alt_m = target_alt_m = property(lambda self: self._pos_z.des_alt_m)
    des_climb_m_s = property(lambda self: self._pos_z.des_climb_m_s)
    # MOTB
    lift_max = property(lambda self: self._motors.lift_max)
    bat_volt_filt_v = property(lambda self: self._motors.bat_volt_filt)
    th_limit = property(lambda self: self._motors.th_limit)
    thr_av_max = property(lambda self: self._motors.throttle_avg_max)
    thr_out_motors = property(lambda self: self._motors.throttle_out)
    fail_flags = property(lambda self: float(self._motors.fail_flags))
