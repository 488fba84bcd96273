"""6-DOF rigid body: quaternion attitude, NED world, FRD body, RK4 with a held wrench.

State is a flat sequence of 13 floats: pn pe pd vn ve vd q0 q1 q2 q3 p q r. The body-frame
force and moment are held over one physics step (zero-order hold, as ArduPilot SITL
does); gravity, the attitude kinematics and the gyroscopic body term are integrated
with RK4. ``rk4_step`` is the one implementation: compiled with numba (it also runs inside
the plant kernel, plant_jit), plain Python under QUAD_SITL_NO_JIT=1, in scalars either way.
"""

from __future__ import annotations

import math

from quad_sitl import jit


def rotation(q0, q1, q2, q3):
    """Body->NED rotation matrix (row-major 9-tuple) of a unit quaternion."""
    q00, q11, q22, q33 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
    q01, q02, q03 = q0 * q1, q0 * q2, q0 * q3
    q12, q13, q23 = q1 * q2, q1 * q3, q2 * q3
    return (
        q00 + q11 - q22 - q33, 2 * (q12 - q03), 2 * (q13 + q02),
        2 * (q12 + q03), q00 - q11 + q22 - q33, 2 * (q23 - q01),
        2 * (q13 - q02), 2 * (q23 + q01), q00 - q11 - q22 + q33,
    )


def euler_from_quat(q0, q1, q2, q3):
    """(roll, pitch, yaw) in rad, ZYX convention as ArduPilot."""
    roll = math.atan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 * q1 + q2 * q2))
    sp = 2 * (q0 * q2 - q3 * q1)
    pitch = math.asin(-1.0 if sp < -1.0 else 1.0 if sp > 1.0 else sp)
    yaw = math.atan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2 * q2 + q3 * q3))
    return roll, pitch, yaw


def quat_from_euler(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def body_rotation_uvw(q0, q1, q2, q3, vn, ve, vd):
    """Body->NED rotation r11..r33 (row-major) of a unit quaternion and the body velocity
    u, v, w of an NED velocity: the snapshot's derived values (Plant, plant_jit)."""
    q00, q11, q22, q33 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
    q01, q02, q03 = q0 * q1, q0 * q2, q0 * q3
    q12, q13, q23 = q1 * q2, q1 * q3, q2 * q3
    r11 = q00 + q11 - q22 - q33
    r12 = 2.0 * (q12 - q03)
    r13 = 2.0 * (q13 + q02)
    r21 = 2.0 * (q12 + q03)
    r22 = q00 - q11 + q22 - q33
    r23 = 2.0 * (q23 - q01)
    r31 = 2.0 * (q13 - q02)
    r32 = 2.0 * (q23 + q01)
    r33 = q00 - q11 - q22 + q33
    return (r11, r12, r13, r21, r22, r23, r31, r32, r33,
            r11 * vn + r21 * ve + r31 * vd, r12 * vn + r22 * ve + r32 * vd, r13 * vn + r23 * ve + r33 * vd)


def _deriv(q0, q1, q2, q3, p, q, r, fx, fy, fz, g, ax, ay, az, cx, cy, cz):
    """RK4 stage: NED acceleration (body specific force rotated, plus gravity), quaternion
    rate and body angular acceleration (applied moment and gyroscopic term)."""
    q00, q11, q22, q33 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
    q01, q02, q03 = q0 * q1, q0 * q2, q0 * q3
    q12, q13, q23 = q1 * q2, q1 * q3, q2 * q3
    an = (q00 + q11 - q22 - q33) * fx + 2.0 * ((q12 - q03) * fy + (q13 + q02) * fz)
    ae = 2.0 * (q12 + q03) * fx + (q00 - q11 + q22 - q33) * fy + 2.0 * (q23 - q01) * fz
    ad = 2.0 * ((q13 - q02) * fx + (q23 + q01) * fy) + (q00 - q11 - q22 + q33) * fz + g
    return (an, ae, ad,
            0.5 * (-q1 * p - q2 * q - q3 * r),
            0.5 * (q0 * p + q2 * r - q3 * q),
            0.5 * (q0 * q - q1 * r + q3 * p),
            0.5 * (q0 * r + q1 * q - q2 * p),
            ax - cx * q * r,
            ay - cy * p * r,
            az - cz * p * q)


def _rk4_step(s, dt, fx, fy, fz, mx, my, mz, inv_m, g, ixx, iyy, izz):
    """In-place RK4 on the 13-state ``s`` with the body force (N) and moment (N.m) held."""
    pn, pe, pd, vn, ve, vd = s[0], s[1], s[2], s[3], s[4], s[5]
    q0, q1, q2, q3, p, q, r = s[6], s[7], s[8], s[9], s[10], s[11], s[12]
    cx, cy, cz = (izz - iyy) / ixx, (ixx - izz) / iyy, (iyy - ixx) / izz
    ax, ay, az = mx / ixx, my / iyy, mz / izz
    fx *= inv_m
    fy *= inv_m
    fz *= inv_m
    h = 0.5 * dt
    a1, b1, c1, e1, f1, g1, h1, p1, s1, t1 = _deriv(q0, q1, q2, q3, p, q, r, fx, fy, fz, g, ax, ay, az,
                                                    cx, cy, cz)
    a2, b2, c2, e2, f2, g2, h2, p2, s2, t2 = _deriv(
        q0 + h * e1, q1 + h * f1, q2 + h * g1, q3 + h * h1, p + h * p1, q + h * s1, r + h * t1,
        fx, fy, fz, g, ax, ay, az, cx, cy, cz)
    a3, b3, c3, e3, f3, g3, h3, p3, s3, t3 = _deriv(
        q0 + h * e2, q1 + h * f2, q2 + h * g2, q3 + h * h2, p + h * p2, q + h * s2, r + h * t2,
        fx, fy, fz, g, ax, ay, az, cx, cy, cz)
    a4, b4, c4, e4, f4, g4, h4, p4, s4, t4 = _deriv(
        q0 + dt * e3, q1 + dt * f3, q2 + dt * g3, q3 + dt * h3, p + dt * p3, q + dt * s3, r + dt * t3,
        fx, fy, fz, g, ax, ay, az, cx, cy, cz)
    w = dt / 6.0
    # velocity stages: v(t + c dt) = v0 + c dt a_prev, so position integrates exactly the RK4
    # combination of the stage velocities
    s[0] = pn + w * (6.0 * vn + dt * (a1 + a2 + a3))
    s[1] = pe + w * (6.0 * ve + dt * (b1 + b2 + b3))
    s[2] = pd + w * (6.0 * vd + dt * (c1 + c2 + c3))
    s[3] = vn + w * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    s[4] = ve + w * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    s[5] = vd + w * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
    q0 += w * (e1 + 2.0 * e2 + 2.0 * e3 + e4)
    q1 += w * (f1 + 2.0 * f2 + 2.0 * f3 + f4)
    q2 += w * (g1 + 2.0 * g2 + 2.0 * g3 + g4)
    q3 += w * (h1 + 2.0 * h2 + 2.0 * h3 + h4)
    n = 1.0 / math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    s[6], s[7], s[8], s[9] = q0 * n, q1 * n, q2 * n, q3 * n
    s[10] = p + w * (p1 + 2.0 * p2 + 2.0 * p3 + p4)
    s[11] = q + w * (s1 + 2.0 * s2 + 2.0 * s3 + s4)
    s[12] = r + w * (t1 + 2.0 * t2 + 2.0 * t3 + t4)


# compiled bottom-up: a kernel calls only kernels
_deriv = jit.kernel(_deriv)
rk4_step = jit.kernel(_rk4_step)


class RigidBody:
    """13-state rigid body. ``state`` is a plain list; assign a new list to change it."""

    def __init__(self, mass_kg, ixx, iyy, izz, gravity):
        self.mass_kg = mass_kg
        self.ixx, self.iyy, self.izz = ixx, iyy, izz
        self.gravity = gravity
        self._arr = jit.new_state(13)     # what rk4_step integrates (the plant may make it a view)
        self.state = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

    @property
    def state(self) -> list:
        if self._state is None:          # the plant kernel advanced the array: read it once
            self._state = self._arr.tolist()
        return self._state

    @state.setter
    def state(self, values) -> None:
        self._state = list(values)
        self._arr[:] = self._state

    def integrate_in(self, arr) -> None:
        """Integrate in place in ``arr`` from now on (13 floats: the plant kernel's view of its
        state), starting from the present state."""
        arr[:] = self.state
        self._arr = arr

    def integrated(self) -> None:
        """The plant kernel advanced the array given to ``integrate_in``: ``state`` reads it."""
        self._state = None

    def step(self, dt, fx, fy, fz, mx, my, mz):
        """Advance by dt with the body force (N) and moment (N.m) held constant."""
        arr = self._arr
        rk4_step(arr, dt, fx, fy, fz, mx, my, mz, 1.0 / self.mass_kg, self.gravity, self.ixx, self.iyy, self.izz)
        s = self._state = arr.tolist() if type(arr) is not list else arr[:]
        return s
