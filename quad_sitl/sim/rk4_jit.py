"""The RK4 rigid-body step compiled with numba: the same arithmetic as
RigidBody.step_python, about 6x cheaper per call (tools/bench_realtime.py).

numba is a dependency; QUAD_SITL_NO_JIT=1 (or numba failing to import) falls back to the
pure-Python step, which gives the same trajectory to rounding (tests/test_rigid_body.py).
"""

from __future__ import annotations

import math

import numpy as np

from quad_sitl import jit

available = jit.available


def new_state():
    s = np.zeros(13)
    s[6] = 1.0
    return s


def _step(s, dt, fx, fy, fz, mx, my, mz, inv_m, g, ixx, iyy, izz):
    """In-place RK4 on s = [pn pe pd vn ve vd q0 q1 q2 q3 p q r] with a held body wrench."""
    cx = (izz - iyy) / ixx
    cy = (ixx - izz) / iyy
    cz = (iyy - ixx) / izz
    ax = mx / ixx
    ay = my / iyy
    az = mz / izz
    fx = fx * inv_m
    fy = fy * inv_m
    fz = fz * inv_m
    vn0, ve0, vd0 = s[3], s[4], s[5]
    q0, q1, q2, q3, p, q, r = s[6], s[7], s[8], s[9], s[10], s[11], s[12]
    h = 0.5 * dt
    acc = np.zeros((4, 3))
    dq = np.zeros((4, 7))
    for k in range(4):
        if k == 0:
            a0, a1, a2, a3, ap, aq, ar = q0, q1, q2, q3, p, q, r
        else:
            c = h if k < 3 else dt
            a0 = q0 + c * dq[k - 1, 0]
            a1 = q1 + c * dq[k - 1, 1]
            a2 = q2 + c * dq[k - 1, 2]
            a3 = q3 + c * dq[k - 1, 3]
            ap = p + c * dq[k - 1, 4]
            aq = q + c * dq[k - 1, 5]
            ar = r + c * dq[k - 1, 6]
        q00, q11, q22, q33 = a0 * a0, a1 * a1, a2 * a2, a3 * a3
        q01, q02, q03 = a0 * a1, a0 * a2, a0 * a3
        q12, q13, q23 = a1 * a2, a1 * a3, a2 * a3
        acc[k, 0] = (q00 + q11 - q22 - q33) * fx + 2.0 * ((q12 - q03) * fy + (q13 + q02) * fz)
        acc[k, 1] = 2.0 * (q12 + q03) * fx + (q00 - q11 + q22 - q33) * fy + 2.0 * (q23 - q01) * fz
        acc[k, 2] = 2.0 * ((q13 - q02) * fx + (q23 + q01) * fy) + (q00 - q11 - q22 + q33) * fz + g
        dq[k, 0] = 0.5 * (-a1 * ap - a2 * aq - a3 * ar)
        dq[k, 1] = 0.5 * (a0 * ap + a2 * ar - a3 * aq)
        dq[k, 2] = 0.5 * (a0 * aq - a1 * ar + a3 * ap)
        dq[k, 3] = 0.5 * (a0 * ar + a1 * aq - a2 * ap)
        dq[k, 4] = ax - cx * aq * ar
        dq[k, 5] = ay - cy * ap * ar
        dq[k, 6] = az - cz * ap * aq
    w = dt / 6.0
    vel0 = (vn0, ve0, vd0)
    for i in range(3):
        s[i] += w * (6.0 * vel0[i] + dt * (acc[0, i] + acc[1, i] + acc[2, i]))
        s[3 + i] = vel0[i] + w * (acc[0, i] + 2.0 * acc[1, i] + 2.0 * acc[2, i] + acc[3, i])
    for i in range(7):
        s[6 + i] += w * (dq[0, i] + 2.0 * dq[1, i] + 2.0 * dq[2, i] + dq[3, i])
    n = 1.0 / math.sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8] + s[9] * s[9])
    for i in range(6, 10):
        s[i] *= n


step = jit.kernel(_step)
