"""Control helpers of ArduPilot's AP_Math/control.cpp and AC_AttitudeControl, on plain floats.

Behaviour follows ArduPilot (AP_Math/control.cpp ``sqrt_controller``, ``inv_sqrt_controller``;
AC_AttitudeControl.cpp ``input_shaping_angle``, ``input_shaping_ang_vel``, ``ang_vel_limit``,
``euler_accel_limit``, ``euler_rate_to_ang_vel``, ``thrust_vector_rotation_angles``); the code is
our own. Quaternions are (w, x, y, z) tuples, body->NED (ArduPilot ``get_quat_body_to_ned``),
Hamilton product, the same convention as ``quad_sitl.sim.rigid_body``. Vectors are 3-tuples.

The helpers the compiled 400 Hz kernels use are written in the kernel files (numba's cache only
notices edits in the file it compiled) and re-exported here: ``lowpass_alpha`` from
``pid_kernel``; ``wrap_pi``, ``sqrt_controller``, ``input_shaping_angle``, ``input_shaping_ang_vel``, ``ang_vel_limit``,
``euler_accel_limit``, ``euler_rate_to_ang_vel``, ``q_mul``, ``q_inv_mul``, ``q_from_rotation_vector``,
``q_normalize``, ``q_from_euler``, ``shape_euler_angles_yaw_rate`` and ``thrust_heading_split``
from ``attitude_kernel``. They stay plain Python functions here.
"""

from __future__ import annotations

import math

from quad_sitl.fc.attitude_kernel import (  # noqa: F401 - re-exported
    ang_vel_limit, euler_accel_limit, euler_rate_to_ang_vel, input_shaping_ang_vel, input_shaping_angle,
    q_from_euler, q_from_rotation_vector, q_inv_mul, q_mul, q_normalize, q_rotate, shape_euler_angles_yaw_rate,
    slew_to, sqrt_controller, thrust_heading_split, wrap_pi)
from quad_sitl.fc.pid_kernel import lowpass_alpha  # noqa: F401 - re-exported

_sqrt = math.sqrt
_acos = math.acos
_atan2 = math.atan2
_sin = math.sin
_cos = math.cos
PI = math.pi
TWO_PI = 2.0 * math.pi
Q_IDENTITY = (1.0, 0.0, 0.0, 0.0)
RAD2DEG = 180.0 / math.pi    # x * RAD2DEG == math.degrees(x), bit for bit, without the call


# --- scalar helpers ---------------------------------------------------------------------
def wrap_2pi(a: float) -> float:
    """Angle wrapped to [0, 2 pi)."""
    if 0.0 <= a < TWO_PI:
        return a
    a = math.fmod(a, TWO_PI)
    return a + TWO_PI if a < 0.0 else a


def inv_sqrt_controller(output: float, p: float, d_max: float) -> float:
    """The error that makes ``sqrt_controller`` (dt = 0) return ``output``."""
    if d_max > 0.0 and p == 0.0:
        return output * output / (2.0 * d_max)
    if d_max <= 0.0:
        return output / p if p != 0.0 else 0.0
    if abs(output) < d_max / p:
        return output / p
    stop = 0.5 * d_max / (p * p) + output * output / (2.0 * d_max)
    return stop if output > 0.0 else -stop


def ang_vel_to_euler_rate(roll: float, pitch: float, wx: float, wy: float, wz: float):
    """Body angular velocity -> 321 Euler angle derivative (None when pitch is +-90 deg)."""
    sr, cr, st, ct = _sin(roll), _cos(roll), _sin(pitch), _cos(pitch)
    if ct == 0.0:
        return None
    tt = st / ct
    return (wx + sr * tt * wy + cr * tt * wz, cr * wy - sr * wz, (sr * wy + cr * wz) / ct)


# --- quaternions ---------------------------------------------------------------------------
def q_conj(q):
    """Inverse of a unit quaternion."""
    return (q[0], -q[1], -q[2], -q[3])


def q_inv_rotate(q, vx: float, vy: float, vz: float):
    """conj(q) * v * q."""
    return q_rotate((q[0], -q[1], -q[2], -q[3]), vx, vy, vz)


def q_from_axis_angle(ax: float, ay: float, az: float, angle: float):
    """Quaternion of the rotation by ``angle`` about the unit axis (ax, ay, az)."""
    if angle == 0.0:
        return Q_IDENTITY
    s = _sin(0.5 * angle)
    return (_cos(0.5 * angle), ax * s, ay * s, az * s)


def q_to_rotation_vector(q):
    """Rotation vector (axis * angle, angle wrapped to [-pi, pi]) of a unit quaternion."""
    q0, q1, q2, q3 = q
    l = _sqrt(q1 * q1 + q2 * q2 + q3 * q3)
    if l == 0.0:
        return (q1, q2, q3)
    k = wrap_pi(2.0 * _atan2(l, q0)) / l
    return (q1 * k, q2 * k, q3 * k)


def q_to_euler(q):
    """(roll, pitch, yaw) rad, 321 convention."""
    q0, q1, q2, q3 = q
    roll = _atan2(2.0 * (q0 * q1 + q2 * q3), 1.0 - 2.0 * (q1 * q1 + q2 * q2))
    sp = 2.0 * (q0 * q2 - q3 * q1)
    pitch = math.asin(-1.0 if sp < -1.0 else 1.0 if sp > 1.0 else sp)
    yaw = _atan2(2.0 * (q0 * q3 + q1 * q2), 1.0 - 2.0 * (q2 * q2 + q3 * q3))
    return roll, pitch, yaw


def thrust_vector_rotation_angles(target, body):
    """Split the rotation body -> target into a thrust-vector tilt and a heading rotation.

    Returns (thrust_correction_q, err_x, err_y, err_z, thrust_angle, thrust_error_angle):
    the tilt (err_x, err_y, body frame rotation vector) moves the body thrust vector onto
    the target's, err_z is the remaining rotation about body z; thrust_angle is the
    current lean angle (rad).
    """
    return thrust_heading_split(target, body)[:6]

