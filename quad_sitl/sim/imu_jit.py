"""The 400 Hz IMU chain of SensorSuite.sample as kernels: white noise and bias on the truth,
the accelerometer's raw error (its factory offset and scale, ACC_RAW_OFS / ACC_RAW_SCALE), then
the INS calibration (INS_GYROFFS subtracted; INS_ACCOFFS subtracted, then x INS_ACCSCAL, as
AP_InertialSensor_Backend corrects a raw sample) and the INS low-pass filters (ArduPilot
LowPassFilter2p, 2-pole Butterworth, direct form II). With the default calibration, which is
exactly the inverse of the raw error, the reading is the truth to the last bit or two.

``k`` holds the constants and the filter state (layout below). With numba it is a float64
array; with QUAD_SITL_NO_JIT=1 the same functions run as plain Python on a list, so every
value stays a Python float. The random draws stay in Python (random.Random streams): the
sensors draw a block of N(0, 1) deviates at a time (``dev``, six per tick: gyro x, y, z, then
accel x, y, z) and the kernel takes the next six at ``k[DEV_AT]``. The truth comes from the
plant's published array (plant_jit's out layout: body rates and specific force).
"""

from __future__ import annotations

import math

import numpy as np

from quad_sitl import jit
from quad_sitl.sim.plant_jit import O_BODY, O_SF

GYRO_BIAS, ACC_BIAS = 0, 3         # rad/s, m/s^2 (x, y, z)
GYRO_SIGMA, ACC_SIGMA = 6, 7       # 1-sigma white noise, rad/s and m/s^2
GYRO_ON, ACC_ON = 8, 9             # filter on (1.0) or off (0.0)
GYRO_COEF, ACC_COEF = 10, 15       # (b0, b1, b2, a1, a2)
GYRO_STATE, ACC_STATE = 20, 26     # (d1, d2) per axis
GYRO_OFS, ACC_OFS, ACC_SCALE = 32, 35, 38   # INS_GYROFFS rad/s, INS_ACCOFFS m/s^2, INS_ACCSCAL (x, y, z)
ACC_RAW_OFS, ACC_RAW_SCALE = 41, 44        # raw = truth / ACC_RAW_SCALE + ACC_RAW_OFS (m/s^2, -; x, y, z)
# the gyro harmonic notch (HarmonicNotchFilter): NOTCH_N filters in use (0 = off), each NOTCH_STRIDE
# floats from NOTCH_BASE: (b0, b1, b2, a1, a2, 1/a0), then (x1, x2, y1, y2) per gyro axis
NOTCH_N, NOTCH_FS, NOTCH_A, NOTCH_Q, NOTCH_SPREAD, NOTCH_COMPOSITE, NOTCH_HARMONICS = 47, 48, 49, 50, 51, 52, 53
NOTCH_BASE, NOTCH_STRIDE, NOTCH_MAX = 54, 18, 24   # NOTCH_MAX: HAL_HNF_MAX_FILTERS of a large board
NOTCH_MAX_HARMONICS = 16
DEV_AT = NOTCH_BASE + NOTCH_STRIDE * NOTCH_MAX  # the next deviate of the block (index into dev)
# the vibration level of the filtered accel (the VIBE record's): a 5 Hz mean, then a 2 Hz mean of
# the squared deviation from it, per axis (m/s^2, (m/s^2)^2)
VIBE_MEAN, VIBE_SQ = DEV_AT + 1, DEV_AT + 4
VIBE_MEAN_ALPHA, VIBE_SQ_ALPHA = 0.0755, 0.0309     # per 400 Hz sample
SIZE = VIBE_SQ + 3
O_RATE = O_BODY + 10                       # p, q, r in the plant's truth


def new_state():
    k = np.zeros(SIZE) if jit.available() else [0.0] * SIZE
    for at in (ACC_SCALE, ACC_RAW_SCALE):
        k[at] = k[at + 1] = k[at + 2] = 1.0
    k[VIBE_MEAN + 2] = -9.80665            # the mean starts at rest
    return k


@jit.helper
def vibe(k, i, a):
    """One sample of axis i into the vibration level."""
    m = k[VIBE_MEAN + i]
    m = m + VIBE_MEAN_ALPHA * (a - m)
    d = a - m
    k[VIBE_MEAN + i] = m
    k[VIBE_SQ + i] = k[VIBE_SQ + i] + VIBE_SQ_ALPHA * (d * d - k[VIBE_SQ + i])



def _noise(k, dev, truth):
    """Truth rate (rad/s) and specific force (m/s^2) plus bias and sigma * the next deviates."""
    i = int(k[DEV_AT])
    k[DEV_AT] = i + 6
    gs, acs = k[GYRO_SIGMA], k[ACC_SIGMA]
    return (truth[O_RATE] + k[GYRO_BIAS] + gs * dev[i],
            truth[O_RATE + 1] + k[GYRO_BIAS + 1] + gs * dev[i + 1],
            truth[O_RATE + 2] + k[GYRO_BIAS + 2] + gs * dev[i + 2],
            truth[O_SF] + (k[ACC_BIAS] + acs * dev[i + 3]),
            truth[O_SF + 1] + (k[ACC_BIAS + 1] + acs * dev[i + 4]),
            truth[O_SF + 2] + (k[ACC_BIAS + 2] + acs * dev[i + 5]))


def _lpf(k, c, i, x):
    """One LowPassFilter2p step of input x, coefficients at k[c:c+5], state at k[i:i+2]."""
    d1, d2 = k[i], k[i + 1]
    d0 = x - d1 * k[c + 3] - d2 * k[c + 4]
    y = d0 * k[c] + d1 * k[c + 1] + d2 * k[c + 2]
    k[i], k[i + 1] = d0, d1
    return y


_lpf_k = jit.kernel(_lpf)


def _correct(k, gx, gy, gz, ax, ay, az):
    """The accelerometer's raw error, then the INS calibration, of one sample (rad/s, m/s^2)."""
    ax = ax / k[ACC_RAW_SCALE] + k[ACC_RAW_OFS]
    ay = ay / k[ACC_RAW_SCALE + 1] + k[ACC_RAW_OFS + 1]
    az = az / k[ACC_RAW_SCALE + 2] + k[ACC_RAW_OFS + 2]
    return (gx - k[GYRO_OFS], gy - k[GYRO_OFS + 1], gz - k[GYRO_OFS + 2],
            (ax - k[ACC_OFS]) * k[ACC_SCALE], (ay - k[ACC_OFS + 1]) * k[ACC_SCALE + 1],
            (az - k[ACC_OFS + 2]) * k[ACC_SCALE + 2])


correct = jit.kernel(_correct)


def _notch_filter_set(k, i, centre_hz):
    """Filter i's coefficients for a centre frequency, with the notch's A and Q (NotchFilter
    init_with_A_and_Q: gain A^2 at the centre, so the attenuation there is exactly INS_HNTCH_ATT)."""
    c = NOTCH_BASE + NOTCH_STRIDE * i
    omega = 2.0 * math.pi * centre_hz / k[NOTCH_FS]
    alpha = math.sin(omega) / (2.0 * k[NOTCH_Q])
    a2_gain = k[NOTCH_A] * k[NOTCH_A]
    k[c] = 1.0 + alpha * a2_gain
    k[c + 1] = -2.0 * math.cos(omega)
    k[c + 2] = 1.0 - alpha * a2_gain
    k[c + 3] = k[c + 1]
    k[c + 4] = 1.0 - alpha
    k[c + 5] = 1.0 / (1.0 + alpha)


_notch_filter_set_k = jit.kernel(_notch_filter_set)


def _notch_update(k, f0, f1, f2, f3, n_centres):
    """HarmonicNotchFilter::update: for each harmonic in the mask and each centre (1, or one per
    motor), one notch (or two / three spread around it); those at or above 0.48 x the sample rate
    are left out. Sets NOTCH_N; returns it."""
    nyquist = k[NOTCH_FS] * 0.48
    composite = int(k[NOTCH_COMPOSITE])
    harmonics = int(k[NOTCH_HARMONICS])
    spread = k[NOTCH_SPREAD]
    n = 0
    for h in range(NOTCH_MAX_HARMONICS):
        if not (harmonics >> h) & 1:
            continue
        for j in range(n_centres):
            f = f0 if j == 0 else f1 if j == 1 else f2 if j == 2 else f3
            centre = min(max(f * (h + 1), 0.0), nyquist)
            if composite != 2 and centre < nyquist and n < NOTCH_MAX:
                _notch_filter_set_k(k, n, centre)
                n += 1
            if composite > 1:
                for side in (centre * (1.0 - spread), centre * (1.0 + spread)):
                    if side < nyquist and n < NOTCH_MAX:
                        _notch_filter_set_k(k, n, side)
                        n += 1
    k[NOTCH_N] = float(n)
    return n


notch_update = jit.kernel(_notch_update)


def _notch_apply(k, axis, x):
    """The gyro sample of one axis through every notch in use (direct form I, NotchFilter::apply)."""
    for i in range(int(k[NOTCH_N])):
        c = NOTCH_BASE + NOTCH_STRIDE * i
        s = c + 6 + 4 * axis
        y = (x * k[c] + k[s] * k[c + 1] + k[s + 1] * k[c + 2] - k[s + 2] * k[c + 3] - k[s + 3] * k[c + 4]) * k[c + 5]
        k[s + 1] = k[s]
        k[s] = x
        k[s + 3] = k[s + 2]
        k[s + 2] = y
        x = y
    return x


_notch_apply_k = jit.kernel(_notch_apply)


def _filters(k, gx, gy, gz, ax, ay, az):
    """The INS calibration, then the filters that are on (in place on their state): the gyro's
    harmonic notch, then the low-pass filters, as AP_InertialSensor_Backend; the vibration level
    of the result; the six outputs."""
    gx, gy, gz, ax, ay, az = correct(k, gx, gy, gz, ax, ay, az)
    if k[NOTCH_N] != 0.0:
        gx = _notch_apply_k(k, 0, gx)
        gy = _notch_apply_k(k, 1, gy)
        gz = _notch_apply_k(k, 2, gz)
    if k[GYRO_ON] != 0.0:
        gx = _lpf_k(k, GYRO_COEF, GYRO_STATE, gx)
        gy = _lpf_k(k, GYRO_COEF, GYRO_STATE + 2, gy)
        gz = _lpf_k(k, GYRO_COEF, GYRO_STATE + 4, gz)
    if k[ACC_ON] != 0.0:
        ax = _lpf_k(k, ACC_COEF, ACC_STATE, ax)
        ay = _lpf_k(k, ACC_COEF, ACC_STATE + 2, ay)
        az = _lpf_k(k, ACC_COEF, ACC_STATE + 4, az)
    vibe(k, 0, ax)
    vibe(k, 1, ay)
    vibe(k, 2, az)
    return gx, gy, gz, ax, ay, az


noise = jit.kernel(_noise)
filters = jit.kernel(_filters)


def _sample(k, dev, truth):
    """noise then filters in one call (no IMU effects and no vibration in between)."""
    gx, gy, gz, ax, ay, az = noise(k, dev, truth)
    return filters(k, gx, gy, gz, ax, ay, az)


sample = jit.kernel(_sample)
