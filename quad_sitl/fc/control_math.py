"""Control helpers of ArduPilot's AP_Math/control.cpp and AC_AttitudeControl, on plain floats.

Behaviour follows ArduPilot (AP_Math/control.cpp ``sqrt_controller``, ``inv_sqrt_controller``;
AC_AttitudeControl.cpp ``input_shaping_angle``, ``input_shaping_ang_vel``, ``ang_vel_limit``,
``euler_accel_limit``, ``euler_rate_to_ang_vel``, ``thrust_vector_rotation_angles``); the code is
our own. Quaternions are (w, x, y, z) tuples, body->NED (ArduPilot ``get_quat_body_to_ned``),
Hamilton product, the same convention as ``quad_sitl.sim.rigid_body``. Vectors are 3-tuples.
"""

from __future__ import annotations

import math

_sqrt = math.sqrt
_acos = math.acos
_atan2 = math.atan2
_sin = math.sin
_cos = math.cos
PI = math.pi
TWO_PI = 2.0 * math.pi
Q_IDENTITY = (1.0, 0.0, 0.0, 0.0)


# --- scalar helpers ---------------------------------------------------------------------
def wrap_pi(a: float) -> float:
    """Angle wrapped to [-pi, pi]."""
    if -PI <= a <= PI:
        return a
    a = math.fmod(a + PI, TWO_PI)
    if a < 0.0:
        a += TWO_PI
    return a - PI


def wrap_2pi(a: float) -> float:
    """Angle wrapped to [0, 2 pi)."""
    if 0.0 <= a < TWO_PI:
        return a
    a = math.fmod(a, TWO_PI)
    return a + TWO_PI if a < 0.0 else a


def lowpass_alpha(dt: float, cutoff_hz: float) -> float:
    """ArduPilot calc_lowpass_alpha_dt: dt / (dt + 1/(2 pi fc)); 1 (no filter) if fc or dt <= 0."""
    if dt <= 0.0 or cutoff_hz <= 0.0:
        return 1.0
    rc = 1.0 / (TWO_PI * cutoff_hz)
    return dt / (dt + rc)


def sqrt_controller(error: float, p: float, second_ord_lim: float, dt: float) -> float:
    """Linear ``p*error`` near zero, ``sqrt(2*a*(|e| - a/(2p^2)))`` beyond ``a/p^2``.

    The output never overshoots the error in one step: |out| <= |error|/dt when dt > 0.
    """
    if second_ord_lim <= 0.0:
        rate = error * p
    elif p == 0.0:
        if error > 0.0:
            rate = _sqrt(2.0 * second_ord_lim * error)
        elif error < 0.0:
            rate = -_sqrt(-2.0 * second_ord_lim * error)
        else:
            rate = 0.0
    else:
        linear_dist = second_ord_lim / (p * p)
        if error > linear_dist:
            rate = _sqrt(2.0 * second_ord_lim * (error - 0.5 * linear_dist))
        elif error < -linear_dist:
            rate = -_sqrt(2.0 * second_ord_lim * (-error - 0.5 * linear_dist))
        else:
            rate = error * p
    if dt > 0.0:
        lim = (error if error > 0.0 else -error) / dt     # abs() without the call
        if rate > lim:
            return lim
        if rate < -lim:
            return -lim
    return rate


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


def input_shaping_ang_vel(target_ang_vel: float, desired_ang_vel: float, accel_max: float,
                          dt: float, input_tc: float = 0.0) -> float:
    """Move ``target_ang_vel`` towards ``desired_ang_vel``: first order with ``input_tc``
    (if > 0), then at most ``accel_max*dt`` per step (if accel_max > 0)."""
    if input_tc > 0.0:
        err = desired_ang_vel - target_ang_vel
        desired_ang_vel = target_ang_vel + sqrt_controller(err, 1.0 / max(input_tc, 0.01), 0.0, dt) * dt
    if accel_max > 0.0:
        d = accel_max * dt
        if desired_ang_vel > target_ang_vel + d:
            return target_ang_vel + d
        if desired_ang_vel < target_ang_vel - d:
            return target_ang_vel - d
    return desired_ang_vel


def input_shaping_angle(error_angle: float, input_tc: float, accel_max: float, target_ang_vel: float,
                        dt: float, desired_ang_vel: float = 0.0, max_ang_vel: float = 0.0) -> float:
    """Angular velocity that brings an angle error to zero with limited deceleration
    (``sqrt_controller`` with gain 1/input_tc) and limited acceleration (slew of the target)."""
    desired_ang_vel += sqrt_controller(error_angle, 1.0 / max(input_tc, 0.01), accel_max, dt)
    if max_ang_vel > 0.0:
        if desired_ang_vel > max_ang_vel:
            desired_ang_vel = max_ang_vel
        elif desired_ang_vel < -max_ang_vel:
            desired_ang_vel = -max_ang_vel
    return input_shaping_ang_vel(target_ang_vel, desired_ang_vel, accel_max, dt, 0.0)


def ang_vel_limit(x: float, y: float, z: float, roll_max: float, pitch_max: float, yaw_max: float):
    """Limit a body rate vector: roll/pitch jointly (elliptic) when both maxima are set."""
    if roll_max == 0.0 or pitch_max == 0.0:
        if roll_max != 0.0:
            x = roll_max if x > roll_max else -roll_max if x < -roll_max else x
        if pitch_max != 0.0:
            y = pitch_max if y > pitch_max else -pitch_max if y < -pitch_max else y
    else:
        nx, ny = x / roll_max, y / pitch_max
        n = _sqrt(nx * nx + ny * ny)
        if n > 1.0:
            x = nx * roll_max / n
            y = ny * pitch_max / n
    if yaw_max != 0.0:
        z = yaw_max if z > yaw_max else -yaw_max if z < -yaw_max else z
    return x, y, z


def euler_accel_limit(roll: float, pitch: float, ax: float, ay: float, az: float):
    """Body-axis acceleration limits translated to the 321 Euler axes (AC_AttitudeControl)."""
    if ax <= 0.0 or ay <= 0.0 or az <= 0.0:
        return ax, ay, az
    sp = min(max(abs(_sin(roll)), 0.1), 1.0)
    cp = min(max(abs(_cos(roll)), 0.1), 1.0)
    st = min(max(abs(_sin(pitch)), 0.1), 1.0)
    ct = min(max(abs(_cos(pitch)), 0.1), 1.0)
    return (ax, min(ay / cp, az / sp),
            min(ax / st, ay / (sp * ct), az / (cp * ct)))


def euler_rate_to_ang_vel(roll: float, pitch: float, er_x: float, er_y: float, er_z: float):
    """321 Euler angle derivative -> body angular velocity."""
    sr, cr, st, ct = _sin(roll), _cos(roll), _sin(pitch), _cos(pitch)
    return (er_x - st * er_z, cr * er_y + sr * ct * er_z, -sr * er_y + ct * cr * er_z)


def ang_vel_to_euler_rate(roll: float, pitch: float, wx: float, wy: float, wz: float):
    """Body angular velocity -> 321 Euler angle derivative (None when pitch is +-90 deg)."""
    sr, cr, st, ct = _sin(roll), _cos(roll), _sin(pitch), _cos(pitch)
    if ct == 0.0:
        return None
    tt = st / ct
    return (wx + sr * tt * wy + cr * tt * wz, cr * wy - sr * wz, (sr * wy + cr * wz) / ct)


def shape_euler_angles_yaw_rate(roll: float, pitch: float, yaw_rate: float, er: float, ep: float,
                                euler_rate, accel_max, input_tc: float, yaw_tc: float, rate_max, dt: float):
    """The shaping of AC_AttitudeControl::input_euler_angle_roll_pitch_euler_rate_yaw with
    feed-forward on: lean angle requests (rad) and a yaw rate (rad/s), from the current target
    Euler angles ``er``, ``ep`` and Euler rates ``euler_rate``; returns the new
    (body-frame rate target, Euler rate target).

    It is ``euler_accel_limit``, ``input_shaping_angle`` (roll, pitch),
    ``input_shaping_ang_vel`` (yaw), ``euler_rate_to_ang_vel``, ``ang_vel_limit`` and
    ``ang_vel_to_euler_rate`` inlined with the same arithmetic (this runs at 400 Hz): the sin
    and cos of the target roll and pitch are computed once for all of them, min/max/abs are
    written as comparisons."""
    sr, cr, st, ct = _sin(er), _cos(er), _sin(ep), _cos(ep)
    ax, ay, az = accel_max
    if not (ax <= 0.0 or ay <= 0.0 or az <= 0.0):      # euler_accel_limit
        a = sr if sr > 0.0 else -sr
        a = 0.1 if 0.1 > a else a
        sp_ = 1.0 if 1.0 < a else a
        a = cr if cr > 0.0 else -cr
        a = 0.1 if 0.1 > a else a
        cp_ = 1.0 if 1.0 < a else a
        a = st if st > 0.0 else -st
        a = 0.1 if 0.1 > a else a
        st_ = 1.0 if 1.0 < a else a
        a = ct if ct > 0.0 else -ct
        a = 0.1 if 0.1 > a else a
        ct_ = 1.0 if 1.0 < a else a
        a, b = ay / cp_, az / sp_
        ay_ = b if b < a else a
        a, b, c = ax / st_, ay / (sp_ * ct_), az / (cp_ * ct_)
        a = b if b < a else a
        az = c if c < a else a
        ay = ay_
    erx, ery, erz = euler_rate
    kp = 1.0 / (0.01 if 0.01 > input_tc else input_tc)
    e = roll - er                                      # input_shaping_angle (roll)
    if not -PI <= e <= PI:
        e = wrap_pi(e)
    d = 0.0 + sqrt_controller(e, kp, ax, dt)
    if ax > 0.0:
        lim = ax * dt
        if d > erx + lim:
            d = erx + lim
        elif d < erx - lim:
            d = erx - lim
    erx = d
    e = pitch - ep                                     # input_shaping_angle (pitch)
    if not -PI <= e <= PI:
        e = wrap_pi(e)
    d = 0.0 + sqrt_controller(e, kp, ay, dt)
    if ay > 0.0:
        lim = ay * dt
        if d > ery + lim:
            d = ery + lim
        elif d < ery - lim:
            d = ery - lim
    ery = d
    d = yaw_rate                                       # input_shaping_ang_vel (yaw)
    if yaw_tc > 0.0:
        d = erz + sqrt_controller(d - erz, 1.0 / (0.01 if 0.01 > yaw_tc else yaw_tc), 0.0, dt) * dt
    if az > 0.0:
        lim = az * dt
        if d > erz + lim:
            d = erz + lim
        elif d < erz - lim:
            d = erz - lim
    erz = d
    # Euler rates -> body rates, limited (ang_vel_limit is a no-op without limits), and back
    wx, wy, wz = erx - st * erz, cr * ery + sr * ct * erz, -sr * ery + ct * cr * erz
    rx, ry, rz = rate_max
    if rx != 0.0 or ry != 0.0 or rz != 0.0:
        wx, wy, wz = ang_vel_limit(wx, wy, wz, rx, ry, rz)
    if ct == 0.0:
        return (wx, wy, wz), (erx, ery, erz)
    tt = st / ct
    return (wx, wy, wz), (wx + sr * tt * wy + cr * tt * wz, cr * wy - sr * wz, (sr * wy + cr * wz) / ct)


# --- quaternions ---------------------------------------------------------------------------
def q_mul(a, b):
    """Hamilton product a*b."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


def q_conj(q):
    """Inverse of a unit quaternion."""
    return (q[0], -q[1], -q[2], -q[3])


def q_inv_mul(a, b):
    """conj(a) * b (the rotation from frame b to frame a for body->NED quaternions)."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3,
            a0 * b1 - a1 * b0 - a2 * b3 + a3 * b2,
            a0 * b2 + a1 * b3 - a2 * b0 - a3 * b1,
            a0 * b3 - a1 * b2 + a2 * b1 - a3 * b0)


def q_normalize(q):
    q0, q1, q2, q3 = q
    n = _sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    if n == 0.0:
        return Q_IDENTITY
    n = 1.0 / n
    return (q0 * n, q1 * n, q2 * n, q3 * n)


def q_rotate(q, vx: float, vy: float, vz: float):
    """q * v * conj(q): a body vector expressed in NED for a body->NED quaternion."""
    w, x, y, z = q
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + y * tz - z * ty,
            vy + w * ty + z * tx - x * tz,
            vz + w * tz + x * ty - y * tx)


def q_inv_rotate(q, vx: float, vy: float, vz: float):
    """conj(q) * v * q."""
    return q_rotate((q[0], -q[1], -q[2], -q[3]), vx, vy, vz)


def q_from_rotation_vector(vx: float, vy: float, vz: float):
    """Quaternion of the rotation by |v| about v (ArduPilot from_axis_angle(Vector3f))."""
    theta = _sqrt(vx * vx + vy * vy + vz * vz)
    if theta == 0.0:
        return Q_IDENTITY
    s = _sin(0.5 * theta) / theta
    return (_cos(0.5 * theta), vx * s, vy * s, vz * s)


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


def q_from_euler(roll: float, pitch: float, yaw: float):
    cr, sr = _cos(0.5 * roll), _sin(0.5 * roll)
    cp, sp = _cos(0.5 * pitch), _sin(0.5 * pitch)
    cy, sy = _cos(0.5 * yaw), _sin(0.5 * yaw)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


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


def thrust_heading_split(target, body):
    """``thrust_vector_rotation_angles`` plus conj(body) * target (w, x, y, z) as items 6..9,
    which the attitude controller reuses. The quaternion helpers are inlined (same
    arithmetic, same order) because this runs every 400 Hz tick."""
    t0, t1, t2, t3 = target
    b0, b1, b2, b3 = body
    # thrust vectors (0,0,-1) of each frame expressed in NED: minus the third column of R
    tx, ty, tz = -2.0 * (t1 * t3 + t0 * t2), -2.0 * (t2 * t3 - t0 * t1), -(1.0 - 2.0 * (t1 * t1 + t2 * t2))
    bx, by, bz = -2.0 * (b1 * b3 + b0 * b2), -2.0 * (b2 * b3 - b0 * b1), -(1.0 - 2.0 * (b1 * b1 + b2 * b2))
    c = -bz
    thrust_angle = _acos(-1.0 if c < -1.0 else 1.0 if c > 1.0 else c)
    cx, cy, cz = by * tz - bz * ty, bz * tx - bx * tz, bx * ty - by * tx
    d = bx * tx + by * ty + bz * tz
    err_angle = _acos(-1.0 if d < -1.0 else 1.0 if d > 1.0 else d)
    n = _sqrt(cx * cx + cy * cy + cz * cz)
    if n == 0.0 or err_angle == 0.0:
        c0, c1, c2, c3 = corr = Q_IDENTITY
        ex = ey = 0.0
    else:
        # axis = q_inv_rotate(body, c/|c|), i.e. q_rotate with the conjugate (w, x, y, z)
        vx, vy, vz = cx / n, cy / n, cz / n
        x, y, z = -b1, -b2, -b3
        rx = 2.0 * (y * vz - z * vy)
        ry = 2.0 * (z * vx - x * vz)
        rz = 2.0 * (x * vy - y * vx)
        ax = vx + b0 * rx + y * rz - z * ry
        ay = vy + b0 * ry + z * rx - x * rz
        az = vz + b0 * rz + x * ry - y * rx
        s = _sin(0.5 * err_angle)          # q_from_axis_angle (err_angle != 0 here)
        c0, c1, c2, c3 = corr = (_cos(0.5 * err_angle), ax * s, ay * s, az * s)
        ex, ey = ax * err_angle, ay * err_angle
    # rot = q_inv_mul(body, target); heading = q_inv_mul(corr, rot)
    r0 = b0 * t0 + b1 * t1 + b2 * t2 + b3 * t3
    r1 = b0 * t1 - b1 * t0 - b2 * t3 + b3 * t2
    r2 = b0 * t2 + b1 * t3 - b2 * t0 - b3 * t1
    r3 = b0 * t3 - b1 * t2 + b2 * t1 - b3 * t0
    h0 = c0 * r0 + c1 * r1 + c2 * r2 + c3 * r3
    h1 = c0 * r1 - c1 * r0 - c2 * r3 + c3 * r2
    h2 = c0 * r2 + c1 * r3 - c2 * r0 - c3 * r1
    h3 = c0 * r3 - c1 * r2 + c2 * r1 - c3 * r0
    # ez = q_to_rotation_vector(heading)[2]
    ln = _sqrt(h1 * h1 + h2 * h2 + h3 * h3)
    if ln == 0.0:
        ez = h3
    else:
        a = 2.0 * _atan2(ln, h0)
        if not -PI <= a <= PI:
            a = wrap_pi(a)
        ez = h3 * (a / ln)
    return corr, ex, ey, ez, thrust_angle, err_angle, r0, r1, r2, r3
