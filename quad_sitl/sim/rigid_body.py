"""6-DOF rigid body: quaternion attitude, NED world, FRD body, RK4 with a held wrench.

State is a flat list of 13 floats: pn pe pd vn ve vd q0 q1 q2 q3 p q r. The body-frame
force and moment are held over one physics step (zero-order hold, as ArduPilot SITL
does); gravity, the attitude kinematics and the gyroscopic body term are integrated
with RK4. Plain floats: numpy on 3-vectors is ~16x slower per step.
"""

from __future__ import annotations

import math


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


class RigidBody:
    def __init__(self, mass_kg, ixx, iyy, izz, gravity):
        self.mass_kg = mass_kg
        self.ixx, self.iyy, self.izz = ixx, iyy, izz
        self.gravity = gravity
        self.state = [0.0] * 13
        self.state[6] = 1.0

    def _deriv(self, s, fx, fy, fz, mx, my, mz):
        _, _, _, vn, ve, vd, q0, q1, q2, q3, p, q, r = s
        inv_m = 1.0 / self.mass_kg
        r11, r12, r13, r21, r22, r23, r31, r32, r33 = rotation(q0, q1, q2, q3)
        an = (r11 * fx + r12 * fy + r13 * fz) * inv_m
        ae = (r21 * fx + r22 * fy + r23 * fz) * inv_m
        ad = (r31 * fx + r32 * fy + r33 * fz) * inv_m + self.gravity
        ixx, iyy, izz = self.ixx, self.iyy, self.izz
        return (
            vn, ve, vd, an, ae, ad,
            0.5 * (-q1 * p - q2 * q - q3 * r),
            0.5 * (q0 * p + q2 * r - q3 * q),
            0.5 * (q0 * q - q1 * r + q3 * p),
            0.5 * (q0 * r + q1 * q - q2 * p),
            (mx - (izz - iyy) * q * r) / ixx,
            (my - (ixx - izz) * p * r) / iyy,
            (mz - (iyy - ixx) * p * q) / izz,
        )

    def step(self, dt, fx, fy, fz, mx, my, mz):
        """Advance by dt with the body force (N) and moment (N.m) held constant."""
        s0 = self.state
        d = self._deriv
        k1 = d(s0, fx, fy, fz, mx, my, mz)
        h = 0.5 * dt
        s1 = [a + h * b for a, b in zip(s0, k1)]
        k2 = d(s1, fx, fy, fz, mx, my, mz)
        s2 = [a + h * b for a, b in zip(s0, k2)]
        k3 = d(s2, fx, fy, fz, mx, my, mz)
        s3 = [a + dt * b for a, b in zip(s0, k3)]
        k4 = d(s3, fx, fy, fz, mx, my, mz)
        w = dt / 6.0
        s = [a + w * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(s0, k1, k2, k3, k4)]
        n = 1.0 / math.sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8] + s[9] * s[9])
        s[6] *= n
        s[7] *= n
        s[8] *= n
        s[9] *= n
        self.state = s
        return s
