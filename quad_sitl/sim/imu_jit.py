"""The 400 Hz IMU chain of SensorSuite.sample as kernels: white noise and bias on the truth,
then the INS calibration (INS_GYROFFS subtracted; INS_ACCOFFS subtracted, then x INS_ACCSCAL, as
AP_InertialSensor_Backend corrects a raw sample) and the INS low-pass filters (ArduPilot
LowPassFilter2p, 2-pole Butterworth, direct form II). With the default calibration (0 and 1)
the correction changes no bit.

``k`` holds the constants and the filter state (layout below). With numba it is a float64
array; with QUAD_SITL_NO_JIT=1 the same functions run as plain Python on a list, so every
value stays a Python float. The random draws stay in Python (random.Random streams): the
kernels get the N(0, 1) deviates as arguments.
"""

from __future__ import annotations

import numpy as np

from quad_sitl import jit

GYRO_BIAS, ACC_BIAS = 0, 3         # rad/s, m/s^2 (x, y, z)
GYRO_SIGMA, ACC_SIGMA = 6, 7       # 1-sigma white noise, rad/s and m/s^2
GYRO_ON, ACC_ON = 8, 9             # filter on (1.0) or off (0.0)
GYRO_COEF, ACC_COEF = 10, 15       # (b0, b1, b2, a1, a2)
GYRO_STATE, ACC_STATE = 20, 26     # (d1, d2) per axis
GYRO_OFS, ACC_OFS, ACC_SCALE = 32, 35, 38   # INS_GYROFFS rad/s, INS_ACCOFFS m/s^2, INS_ACCSCAL (x, y, z)
SIZE = 41


def new_state():
    k = np.zeros(SIZE) if jit.available() else [0.0] * SIZE
    k[ACC_SCALE] = k[ACC_SCALE + 1] = k[ACC_SCALE + 2] = 1.0
    return k


def _noise(k, p, q, r, ax, ay, az, n0, n1, n2, n3, n4, n5):
    """Truth rate (rad/s) and specific force (m/s^2) plus bias and sigma * deviate."""
    gs, acs = k[GYRO_SIGMA], k[ACC_SIGMA]
    return (p + k[GYRO_BIAS] + gs * n0,
            q + k[GYRO_BIAS + 1] + gs * n1,
            r + k[GYRO_BIAS + 2] + gs * n2,
            ax + (k[ACC_BIAS] + acs * n3),
            ay + (k[ACC_BIAS + 1] + acs * n4),
            az + (k[ACC_BIAS + 2] + acs * n5))


def _lpf(k, c, i, x):
    """One LowPassFilter2p step of input x, coefficients at k[c:c+5], state at k[i:i+2]."""
    d1, d2 = k[i], k[i + 1]
    d0 = x - d1 * k[c + 3] - d2 * k[c + 4]
    y = d0 * k[c] + d1 * k[c + 1] + d2 * k[c + 2]
    k[i], k[i + 1] = d0, d1
    return y


_lpf_k = jit.kernel(_lpf)


def _correct(k, gx, gy, gz, ax, ay, az):
    """The INS calibration of one raw sample (rad/s, m/s^2)."""
    return (gx - k[GYRO_OFS], gy - k[GYRO_OFS + 1], gz - k[GYRO_OFS + 2],
            (ax - k[ACC_OFS]) * k[ACC_SCALE], (ay - k[ACC_OFS + 1]) * k[ACC_SCALE + 1],
            (az - k[ACC_OFS + 2]) * k[ACC_SCALE + 2])


correct = jit.kernel(_correct)


def _filters(k, gx, gy, gz, ax, ay, az):
    """The INS calibration, then the filters that are on (in place on their state); the six outputs."""
    gx, gy, gz, ax, ay, az = correct(k, gx, gy, gz, ax, ay, az)
    if k[GYRO_ON] != 0.0:
        gx = _lpf_k(k, GYRO_COEF, GYRO_STATE, gx)
        gy = _lpf_k(k, GYRO_COEF, GYRO_STATE + 2, gy)
        gz = _lpf_k(k, GYRO_COEF, GYRO_STATE + 4, gz)
    if k[ACC_ON] != 0.0:
        ax = _lpf_k(k, ACC_COEF, ACC_STATE, ax)
        ay = _lpf_k(k, ACC_COEF, ACC_STATE + 2, ay)
        az = _lpf_k(k, ACC_COEF, ACC_STATE + 4, az)
    return gx, gy, gz, ax, ay, az


noise = jit.kernel(_noise)
filters = jit.kernel(_filters)


def _sample(k, p, q, r, ax, ay, az, n0, n1, n2, n3, n4, n5):
    """noise then filters in one call (no IMU effects and no vibration in between)."""
    gx, gy, gz, ax, ay, az = noise(k, p, q, r, ax, ay, az, n0, n1, n2, n3, n4, n5)
    return filters(k, gx, gy, gz, ax, ay, az)


sample = jit.kernel(_sample)
