"""The attitude controller's 400 Hz arithmetic as numba kernels on a float64 state array.

The state of ``quad_sitl.fc.attitude.AttitudeControl`` that the kernels read and write (the
attitude target quaternion, the Euler-rate and body-rate feed-forward targets, the last angle
error) and the gains they use sit in one array, laid out by the offsets below; the kernels
update it in place and return only what the Python side reads. The arithmetic is that of the
Python code it replaced, in the same order (tests/test_fc_golden.py hashes it bit for bit).

The helpers the kernels call (``wrap_pi``, ``sqrt_controller``, input shaping, the quaternion
products, ``shape_euler_angles_yaw_rate``, ``thrust_heading_split``) are plain Python functions,
re-exported by ``control_math``; ``@jitable`` (numba's register_jitable) lets the kernels compile
them in as well. They live in this file because numba's cache only notices edits in the file it
compiled.
"""

from __future__ import annotations

import math

from quad_sitl import jit

_sqrt, _acos, _atan2, _sin, _cos, _asin = math.sqrt, math.acos, math.atan2, math.sin, math.cos, math.asin
PI = math.pi
TWO_PI = 2.0 * math.pi
Q_IDENTITY = (1.0, 0.0, 0.0, 0.0)
THRUST_ERROR_ANGLE = math.radians(30.0)     # AC_ATTITUDE_THRUST_ERROR_ANGLE_RAD

if jit.available():
    import numpy as np
    from numba.extending import overload, register_jitable as jitable

    @overload(math.fmod)
    def _fmod(x, y):
        """numba has no math.fmod; numpy's fmod is the same exact IEEE remainder."""
        return lambda x, y: np.fmod(x, y)
else:
    def jitable(fn):
        return fn

# --- state layout ------------------------------------------------------------------------------
ATT_TARGET = 0            # 4: attitude target quaternion (w, x, y, z), body->NED
EULER_RATE_TARGET = 4     # 3: Euler angle rate target (rad/s)
ANG_VEL_TARGET = 7        # 3: feed-forward body rate of the target frame (rad/s)
ATT_ERROR = 10            # 4: conj(body) * target of the last run
DT = 14
ANG_P = 15                # 3: ATC_ANG_*_P
ACCEL_MAX = 18            # 3: rad/s^2
RATE_MAX = 21             # 3: rad/s (0: no limit)
RATE_FF = 24              # ATC_RATE_FF_ENAB (0/1)
INPUT_TC = 25
SQRT_LIM = 26             # 3: sqrt-controller second-order limits
HEADING_ERROR_MAX = 29
HAS_HEADING_ERROR_MAX = 30
USE_SQRT = 31
RATE_Y_TC = 32
ANGLE_P_SCALE = 33        # 3: landed gain reduction of the angle P gains
RATE_RP_TC = 36           # ACRO roll/pitch rate shaping time constant
SLEW_YAW = 37             # ATC_SLEW_YAW, rad/s
ANGLE_LIMIT_TC = 38       # ATC_ANG_LIM_TC, s
ANGLE_BOOST = 39          # ATC_ANGLE_BOOST (0/1)
STATE_SIZE = 40
ANGLE_LIMIT_THROTTLE_MAX = 0.8      # AC_ATTITUDE_CONTROL_ANGLE_LIMIT_THROTTLE_MAX


# --- helpers (plain Python; re-exported by control_math) -------------------------------------
@jitable
def wrap_pi(a: float) -> float:
    """Angle wrapped to [-pi, pi]."""
    if -PI <= a <= PI:
        return a
    a = math.fmod(a + PI, TWO_PI)
    if a < 0.0:
        a += TWO_PI
    return a - PI


@jitable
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


@jitable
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


@jitable
def trig_clamp(x: float) -> float:
    """min(max(abs(x), 0.1), 1.0) written as comparisons (euler_accel_limit's sin/cos bound)."""
    a = x if x > 0.0 else -x
    a = 0.1 if 0.1 > a else a
    return 1.0 if 1.0 < a else a


@jitable
def lean_rate(error: float, kp: float, accel_max: float, dt: float) -> float:
    """The sqrt-controller rate of input_shaping_angle for an angle error (wrapped to +-pi)."""
    if not -PI <= error <= PI:
        error = wrap_pi(error)
    return 0.0 + sqrt_controller(error, kp, accel_max, dt)


@jitable
def input_shaping_angle(error_angle: float, input_tc: float, accel_max: float, target_ang_vel: float,
                        dt: float) -> float:
    """AC_AttitudeControl::input_shaping_angle without a desired rate or a rate limit: the
    angular velocity that brings an angle error to zero with limited deceleration (sqrt
    controller, gain 1/input_tc) and limited acceleration (``target_ang_vel`` slewed)."""
    kp = 1.0 / (0.01 if 0.01 > input_tc else input_tc)                 # 1 / max(input_tc, 0.01)
    return slew_to(lean_rate(error_angle, kp, accel_max, dt), target_ang_vel, accel_max, dt)


@jitable
def slew_to(desired: float, rate: float, accel_max: float, dt: float) -> float:
    """``desired`` at most accel_max*dt away from ``rate`` (no limit if accel_max <= 0)."""
    if accel_max > 0.0:
        lim = accel_max * dt
        if desired > rate + lim:
            return rate + lim
        if desired < rate - lim:
            return rate - lim
    return desired


@jitable
def input_shaping_ang_vel(target_ang_vel: float, desired_ang_vel: float, accel_max: float,
                          dt: float, input_tc: float = 0.0) -> float:
    """Move ``target_ang_vel`` towards ``desired_ang_vel``: first order with ``input_tc``
    (if > 0), then at most ``accel_max*dt`` per step (if accel_max > 0)."""
    if input_tc > 0.0:
        err = desired_ang_vel - target_ang_vel
        p = 1.0 / (0.01 if 0.01 > input_tc else input_tc)              # 1 / max(input_tc, 0.01)
        desired_ang_vel = target_ang_vel + sqrt_controller(err, p, 0.0, dt) * dt
    return slew_to(desired_ang_vel, target_ang_vel, accel_max, dt)


@jitable
def euler_accel_limit(roll: float, pitch: float, ax: float, ay: float, az: float):
    """Body-axis acceleration limits translated to the 321 Euler axes (AC_AttitudeControl)."""
    if ax <= 0.0 or ay <= 0.0 or az <= 0.0:
        return ax, ay, az
    sp, cp = trig_clamp(_sin(roll)), trig_clamp(_cos(roll))
    st, ct = trig_clamp(_sin(pitch)), trig_clamp(_cos(pitch))
    a, b = ay / cp, az / sp                                            # min() as comparisons
    ay_ = b if b < a else a
    a, b, c = ax / st, ay / (sp * ct), az / (cp * ct)
    a = b if b < a else a
    return ax, ay_, (c if c < a else a)


@jitable
def euler_rate_to_ang_vel(roll: float, pitch: float, er_x: float, er_y: float, er_z: float):
    """321 Euler angle derivative -> body angular velocity."""
    sr, cr, st, ct = _sin(roll), _cos(roll), _sin(pitch), _cos(pitch)
    return (er_x - st * er_z, cr * er_y + sr * ct * er_z, -sr * er_y + ct * cr * er_z)


@jitable
def euler_rate_or(roll: float, pitch: float, wx: float, wy: float, wz: float, fx: float, fy: float, fz: float):
    """Body angular velocity -> 321 Euler angle derivative; (fx, fy, fz) at pitch +-90 deg
    (control_math.ang_vel_to_euler_rate, with the fallback instead of None)."""
    sr, cr, st, ct = _sin(roll), _cos(roll), _sin(pitch), _cos(pitch)
    if ct == 0.0:
        return fx, fy, fz
    tt = st / ct
    return (wx + sr * tt * wy + cr * tt * wz, cr * wy - sr * wz, (sr * wy + cr * wz) / ct)


@jitable
def body_ff_from_euler_rate(roll: float, pitch: float, erx: float, ery: float, erz: float,
                            rx: float, ry: float, rz: float):
    """An Euler rate target -> (body-rate target limited to (rx, ry, rz), its Euler rates)."""
    wx, wy, wz = euler_rate_to_ang_vel(roll, pitch, erx, ery, erz)
    wx, wy, wz = ang_vel_limit(wx, wy, wz, rx, ry, rz)
    return (wx, wy, wz), euler_rate_or(roll, pitch, wx, wy, wz, erx, ery, erz)


@jitable
def shape_euler_angles_yaw_rate(roll: float, pitch: float, yaw_rate: float, er: float, ep: float,
                                euler_rate, accel_max, input_tc: float, yaw_tc: float, rate_max, dt: float):
    """The shaping of AC_AttitudeControl::input_euler_angle_roll_pitch_euler_rate_yaw with
    feed-forward on: lean angle requests (rad) and a yaw rate (rad/s), from the current target
    Euler angles ``er``, ``ep`` and Euler rates ``euler_rate``; returns the new
    (body-frame rate target, Euler rate target).

    It is ``euler_accel_limit``, ``input_shaping_angle`` (roll, pitch),
    ``input_shaping_ang_vel`` (yaw), ``euler_rate_to_ang_vel``, ``ang_vel_limit`` and
    ``ang_vel_to_euler_rate`` with the same arithmetic."""
    ax, ay, az = euler_accel_limit(er, ep, accel_max[0], accel_max[1], accel_max[2])
    erx, ery, erz = euler_rate
    kp = 1.0 / (0.01 if 0.01 > input_tc else input_tc)
    erx = slew_to(lean_rate(roll - er, kp, ax, dt), erx, ax, dt)       # input_shaping_angle (roll)
    ery = slew_to(lean_rate(pitch - ep, kp, ay, dt), ery, ay, dt)      # input_shaping_angle (pitch)
    erz = input_shaping_ang_vel(erz, yaw_rate, az, dt, yaw_tc)
    return body_ff_from_euler_rate(er, ep, erx, ery, erz, rate_max[0], rate_max[1], rate_max[2])


@jitable
def q_mul(a, b):
    """Hamilton product a*b."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@jitable
def q_rotate(q, vx: float, vy: float, vz: float):
    """q * v * conj(q): a body vector expressed in NED for a body->NED quaternion."""
    w, x, y, z = q
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + y * tz - z * ty,
            vy + w * ty + z * tx - x * tz,
            vz + w * tz + x * ty - y * tx)


@jitable
def q_inv_mul(a, b):
    """conj(a) * b (the rotation from frame b to frame a for body->NED quaternions)."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3,
            a0 * b1 - a1 * b0 - a2 * b3 + a3 * b2,
            a0 * b2 + a1 * b3 - a2 * b0 - a3 * b1,
            a0 * b3 - a1 * b2 + a2 * b1 - a3 * b0)


@jitable
def q_normalize(q):
    q0, q1, q2, q3 = q
    n = _sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    if n == 0.0:
        return Q_IDENTITY
    n = 1.0 / n
    return (q0 * n, q1 * n, q2 * n, q3 * n)


@jitable
def q_from_rotation_vector(vx: float, vy: float, vz: float):
    """Quaternion of the rotation by |v| about v (ArduPilot from_axis_angle(Vector3f))."""
    theta = _sqrt(vx * vx + vy * vy + vz * vz)
    if theta == 0.0:
        return Q_IDENTITY
    s = _sin(0.5 * theta) / theta
    return (_cos(0.5 * theta), vx * s, vy * s, vz * s)


@jitable
def q_from_euler(roll: float, pitch: float, yaw: float):
    cr, sr = _cos(0.5 * roll), _sin(0.5 * roll)
    cp, sp = _cos(0.5 * pitch), _sin(0.5 * pitch)
    cy, sy = _cos(0.5 * yaw), _sin(0.5 * yaw)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


@jitable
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
        ax, ay, az = q_rotate((b0, -b1, -b2, -b3), cx / n, cy / n, cz / n)   # q_inv_rotate(body, c/|c|)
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


# --- kernels -----------------------------------------------------------------------------------
@jitable
def _set3(s, k, v):
    """s[k:k+3] = v (a slice assignment of a tuple is not numba code)."""
    s[k], s[k + 1], s[k + 2] = v[0], v[1], v[2]


@jitable
def _set4(s, k, q):
    s[k], s[k + 1], s[k + 2], s[k + 3] = q[0], q[1], q[2], q[3]




@jitable
def _update_target(s):
    """Advance the attitude target by its feed-forward rate over dt; its Euler angles."""
    wx, wy, wz = s[ANG_VEL_TARGET], s[ANG_VEL_TARGET + 1], s[ANG_VEL_TARGET + 2]
    if wx != 0.0 or wy != 0.0 or wz != 0.0:
        dt = s[DT]
        vx, vy, vz = wx * dt, wy * dt, wz * dt
        theta = _sqrt(vx * vx + vy * vy + vz * vz)
        a = (s[ATT_TARGET], s[ATT_TARGET + 1], s[ATT_TARGET + 2], s[ATT_TARGET + 3])
        if theta == 0.0:
            _set4(s, ATT_TARGET, q_normalize(q_mul(a, Q_IDENTITY)))
        else:
            # q_normalize(q_mul(target, q_from_rotation_vector(v))), written out
            k = _sin(0.5 * theta) / theta
            b0, b1, b2, b3 = _cos(0.5 * theta), vx * k, vy * k, vz * k
            a0, a1, a2, a3 = a
            q0 = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3
            q1 = a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2
            q2 = a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1
            q3 = a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0
            n = _sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
            if n == 0.0:
                _set4(s, ATT_TARGET, Q_IDENTITY)
            else:
                n = 1.0 / n
                s[ATT_TARGET], s[ATT_TARGET + 1] = q0 * n, q1 * n
                s[ATT_TARGET + 2], s[ATT_TARGET + 3] = q2 * n, q3 * n
    # q_to_euler(target), written out
    q0, q1, q2, q3 = s[ATT_TARGET], s[ATT_TARGET + 1], s[ATT_TARGET + 2], s[ATT_TARGET + 3]
    sp = 2.0 * (q0 * q2 - q3 * q1)
    return (_atan2(2.0 * (q0 * q1 + q2 * q3), 1.0 - 2.0 * (q1 * q1 + q2 * q2)),
            _asin(-1.0 if sp < -1.0 else 1.0 if sp > 1.0 else sp),
            _atan2(2.0 * (q0 * q3 + q1 * q2), 1.0 - 2.0 * (q2 * q2 + q3 * q3)))


update_target = jit.kernel(_update_target)


@jitable
def _run_quat(s, b0, b1, b2, b3, gyro_z):
    """attitude_controller_run_quat: target vs body attitude -> body-rate target.
    Returns (rate x, y, z, thrust angle, thrust error angle, feed-forward scalar)."""
    body = (b0, b1, b2, b3)
    target = (s[ATT_TARGET], s[ATT_TARGET + 1], s[ATT_TARGET + 2], s[ATT_TARGET + 3])
    corr, ex, ey, ez, thrust_angle, terr, r0, r1, r2, r3 = thrust_heading_split(target, body)
    if s[HAS_HEADING_ERROR_MAX] != 0.0:
        hmax = s[HEADING_ERROR_MAX]
        if ez > hmax or ez < -hmax:                         # abs(ez) > hmax
            w = wrap_pi(ez)
            w = w if w < hmax else hmax                     # max(-hmax, min(hmax, w))
            ez = w if w > -hmax else -hmax
            target = q_mul(q_mul(body, corr), q_from_rotation_vector(0.0, 0.0, ez))
            _set4(s, ATT_TARGET, target)
            r0, r1, r2, r3 = q_inv_mul(body, target)
    # angle error -> body rate (sqrt controller with ATC_ANG_*_P and ATC_ACCEL_*_MAX / 2)
    dt = s[DT]
    sq = s[USE_SQRT] != 0.0
    kx, ky, kz = s[ANG_P] * s[ANGLE_P_SCALE], s[ANG_P + 1] * s[ANGLE_P_SCALE + 1], s[ANG_P + 2] * s[ANGLE_P_SCALE + 2]
    wx = sqrt_controller(ex, kx, s[SQRT_LIM], dt) if sq and s[ACCEL_MAX] != 0.0 else kx * ex
    wy = sqrt_controller(ey, ky, s[SQRT_LIM + 1], dt) if sq and s[ACCEL_MAX + 1] != 0.0 else ky * ey
    wz = sqrt_controller(ez, kz, s[SQRT_LIM + 2], dt) if sq and s[ACCEL_MAX + 2] != 0.0 else kz * ez
    rx, ry, rz = s[RATE_MAX], s[RATE_MAX + 1], s[RATE_MAX + 2]
    if rx != 0.0 or ry != 0.0 or rz != 0.0:                 # all zero: ang_vel_limit is a no-op
        wx, wy, wz = ang_vel_limit(wx, wy, wz, rx, ry, rz)
    # feed-forward: the target's own rate, seen from the body
    fx, fy, fz = q_rotate((r0, r1, r2, r3), s[ANG_VEL_TARGET], s[ANG_VEL_TARGET + 1], s[ANG_VEL_TARGET + 2])
    ffs = 1.0
    if terr > 2.0 * THRUST_ERROR_ANGLE:
        wz = gyro_z
    elif terr > THRUST_ERROR_ANGLE:
        ffs = 1.0 - (terr - THRUST_ERROR_ANGLE) / THRUST_ERROR_ANGLE
        wx += fx * ffs
        wy += fy * ffs
        wz += fz
        wz = gyro_z * (1.0 - ffs) + wz * ffs
    else:
        wx += fx
        wy += fy
        wz += fz
    s[ATT_ERROR], s[ATT_ERROR + 1], s[ATT_ERROR + 2], s[ATT_ERROR + 3] = r0, r1, r2, r3
    return wx, wy, wz, thrust_angle, terr, ffs


run_quat = jit.kernel(_run_quat)


@jitable
def _zero_rate_targets(s):
    """Feed-forward off: no Euler-rate or body-rate targets."""
    for k in range(3):
        s[EULER_RATE_TARGET + k] = s[ANG_VEL_TARGET + k] = 0.0


@jitable
def _run_with_euler(s, er, ep, ey, b0, b1, b2, b3, gyro_z):
    """The attitude run after an input shaping; (Euler target, run_quat's results)."""
    wx, wy, wz, thrust_angle, terr, ffs = _run_quat(s, b0, b1, b2, b3, gyro_z)
    return er, ep, ey, wx, wy, wz, thrust_angle, terr, ffs


def _euler_angle_euler_rate_yaw(s, roll, pitch, yaw_rate, b0, b1, b2, b3, gyro_z):
    """input_euler_angle_roll_pitch_euler_rate_yaw then the attitude run. Returns the Euler
    target (3), the body-rate target (3), thrust angle, thrust error angle, feed-forward scalar."""
    er, ep, ey = _update_target(s)
    dt = s[DT]
    if s[RATE_FF] == 0.0:
        ey = ey + yaw_rate * dt
        er, ep = roll, pitch
        _set4(s, ATT_TARGET, q_from_euler(er, ep, ey))
        _zero_rate_targets(s)
    else:
        w, e = shape_euler_angles_yaw_rate(
            roll, pitch, yaw_rate, er, ep, (s[EULER_RATE_TARGET], s[EULER_RATE_TARGET + 1], s[EULER_RATE_TARGET + 2]),
            (s[ACCEL_MAX], s[ACCEL_MAX + 1], s[ACCEL_MAX + 2]), s[INPUT_TC], s[RATE_Y_TC],
            (s[RATE_MAX], s[RATE_MAX + 1], s[RATE_MAX + 2]), dt)
        _set3(s, ANG_VEL_TARGET, w)
        _set3(s, EULER_RATE_TARGET, e)
    return _run_with_euler(s, er, ep, ey, b0, b1, b2, b3, gyro_z)


euler_angle_euler_rate_yaw = jit.kernel(_euler_angle_euler_rate_yaw)


def _euler_angle_yaw(s, roll, pitch, yaw, slew_yaw, b0, b1, b2, b3, gyro_z):
    """input_euler_angle_roll_pitch_yaw (absolute yaw, optionally slewed at ATC_SLEW_YAW) then
    the attitude run; returns as euler_angle_euler_rate_yaw."""
    er, ep, ey = _update_target(s)
    dt, smax = s[DT], s[SLEW_YAW]
    if s[RATE_FF] != 0.0:
        ax, ay, az = euler_accel_limit(er, ep, s[ACCEL_MAX], s[ACCEL_MAX + 1], s[ACCEL_MAX + 2])
        tc = s[INPUT_TC]
        kp = 1.0 / (0.01 if 0.01 > tc else tc)
        erx = slew_to(lean_rate(roll - er, kp, ax, dt), s[EULER_RATE_TARGET], ax, dt)
        ery = slew_to(lean_rate(pitch - ep, kp, ay, dt), s[EULER_RATE_TARGET + 1], ay, dt)
        erz = slew_to(lean_rate(yaw - ey, kp, az, dt), s[EULER_RATE_TARGET + 2], az, dt)
        if slew_yaw:                                        # max(-smax, min(smax, erz))
            erz = erz if erz < smax else smax
            erz = erz if erz > -smax else -smax
        w, e = body_ff_from_euler_rate(er, ep, erx, ery, erz, s[RATE_MAX], s[RATE_MAX + 1], s[RATE_MAX + 2])
        _set3(s, ANG_VEL_TARGET, w)
        _set3(s, EULER_RATE_TARGET, e)
    else:
        if slew_yaw:
            err = wrap_pi(yaw - ey)
            err = err if err < smax * dt else smax * dt     # max(-smax dt, min(smax dt, err))
            err = err if err > -smax * dt else -smax * dt
            yaw = wrap_pi(ey + err)
        er, ep, ey = roll, pitch, yaw
        _set4(s, ATT_TARGET, q_from_euler(er, ep, ey))
        _zero_rate_targets(s)
    return _run_with_euler(s, er, ep, ey, b0, b1, b2, b3, gyro_z)


euler_angle_yaw = jit.kernel(_euler_angle_yaw)


def _rate_bf(s, p, q, r, b0, b1, b2, b3, gyro_z):
    """input_rate_bf_roll_pitch_yaw (ACRO body rates, rad/s) then the attitude run; returns as
    euler_angle_euler_rate_yaw."""
    er, ep, ey = _update_target(s)
    dt = s[DT]
    if s[RATE_FF] != 0.0:
        tc = s[RATE_RP_TC]
        wx = input_shaping_ang_vel(s[ANG_VEL_TARGET], p, s[ACCEL_MAX], dt, tc)
        wy = input_shaping_ang_vel(s[ANG_VEL_TARGET + 1], q, s[ACCEL_MAX + 1], dt, tc)
        wz = input_shaping_ang_vel(s[ANG_VEL_TARGET + 2], r, s[ACCEL_MAX + 2], dt, s[RATE_Y_TC])
        s[ANG_VEL_TARGET], s[ANG_VEL_TARGET + 1], s[ANG_VEL_TARGET + 2] = wx, wy, wz
        _set3(s, EULER_RATE_TARGET, euler_rate_or(er, ep, wx, wy, wz, s[EULER_RATE_TARGET],
                                                  s[EULER_RATE_TARGET + 1], s[EULER_RATE_TARGET + 2]))
    else:
        target = (s[ATT_TARGET], s[ATT_TARGET + 1], s[ATT_TARGET + 2], s[ATT_TARGET + 3])
        _set4(s, ATT_TARGET, q_normalize(q_mul(target, q_from_rotation_vector(p * dt, q * dt, r * dt))))
        _zero_rate_targets(s)
    return _run_with_euler(s, er, ep, ey, b0, b1, b2, b3, gyro_z)


rate_bf = jit.kernel(_rate_bf)


def _reset_yaw(s, b0, b1, b2, b3, roll, pitch, yaw, reset_rate):
    """reset_yaw_target_and_rate: the target turned to the body's heading (lean kept); with
    ``reset_rate`` the yaw rate targets zeroed. (roll, pitch, yaw): the current Euler target."""
    heading = _atan2(2.0 * (b0 * b3 + b1 * b2), 1.0 - 2.0 * (b2 * b2 + b3 * b3))    # q_to_euler(body)[2]
    target = (s[ATT_TARGET], s[ATT_TARGET + 1], s[ATT_TARGET + 2], s[ATT_TARGET + 3])
    _set4(s, ATT_TARGET, q_mul(q_from_rotation_vector(0.0, 0.0, heading - yaw), target))
    if reset_rate:
        s[EULER_RATE_TARGET + 2] = 0.0
        _set3(s, ANG_VEL_TARGET, euler_rate_to_ang_vel(roll, pitch, s[EULER_RATE_TARGET],
                                                       s[EULER_RATE_TARGET + 1], 0.0))


reset_yaw = jit.kernel(_reset_yaw)


def _throttle_out(s, throttle, apply_angle_boost, thr_max, hover, mix, lean_max, b1, b2, thrust_angle):
    """set_throttle_out: the alt-hold lean limit filtered toward the lean that still leaves the
    throttle to hold altitude (update_althold_lean_angle_max), the angle boost (throttle /
    cos(tilt); none beyond 84 deg of tilt, get_throttle_boosted), the motors' throttle_avg_max
    (set_throttle_avg_max). ``thr_max`` the motors' throttle_thrust_max, ``hover`` their hover
    throttle, ``mix`` the throttle-RPY mix, (b1, b2) the body quaternion's x, y. Returns
    (althold lean max rad, angle boost, throttle to the motors, throttle_avg_max)."""
    thr_in = throttle
    if thr_max == 0.0:
        lean_max = 0.0
    else:
        a = throttle / (ANGLE_LIMIT_THROTTLE_MAX * thr_max)
        a = a if a < 1.0 else 1.0
        a = _acos(a if a > 0.0 else 0.0)
        dt = s[DT]
        lean_max += (dt / (dt + s[ANGLE_LIMIT_TC])) * (a - lean_max)
    if not apply_angle_boost or s[ANGLE_BOOST] == 0.0:
        boost = 0.0
    else:
        x = 10.0 * (1.0 - 2.0 * (b1 * b1 + b2 * b2))      # 10 cos(roll) cos(pitch)
        x = x if x < 1.0 else 1.0
        inverted = x if x > 0.0 else 0.0
        x = _cos(thrust_angle)
        x = x if x < 1.0 else 1.0
        out = throttle * inverted * (1.0 / (x if x > 0.1 else 0.1))
        x = out - throttle
        x = x if x < 1.0 else 1.0
        boost = x if x > -1.0 else -1.0
        throttle = out
    t = thr_in if thr_in > throttle else throttle
    t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
    k = 1.0 - mix
    v = t * (k if k > 0.0 else 0.0) + hover * mix
    return lean_max, boost, throttle, v if v > t else t


throttle_out = jit.kernel(_throttle_out)
