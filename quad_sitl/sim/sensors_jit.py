"""The slower sensors of SensorSuite.sample as one kernel: barometer (50 Hz), compass (100 Hz)
and the analog battery monitor (10 Hz), each when due, and with the IMU chain (imu_jit) one
compiled call per tick. The GPS (5 Hz, a queue of lagged fixes) stays in Python.

``s`` holds the constants, the state and the latest readings (layout below); ``sdev`` the N(0, 1)
deviates of the three streams, a block each (the baro's, the compass's, the battery's: the
draws of their ``random.Random`` in the same order, see sensors.py). A call returns the bits of
what it sampled (NEW_*) and of the blocks it used up (REFILL_*), which the suite refills before
the next call. With QUAD_SITL_NO_JIT=1 the same functions run plain on lists.
"""

from __future__ import annotations

import numpy as np

from quad_sitl import jit
from quad_sitl.sim import imu_jit
from quad_sitl.sim.plant_jit import O_BODY, O_ROT, OUT_SIZE, PACK_AT
from quad_sitl.sim.battery import CURRENT_A, VOLTAGE_V

# Earth magnetic field at the home area (Madrid/Leganes, ~40.3 N 3.8 W, 2026), gauss, NED.
# Estimate from WMM-2025-like values: total ~0.450 G, inclination ~55 deg, declination ~+0.4 deg.
EARTH_FIELD_G = (0.258, 0.0018, 0.368)
_MN, _ME, _MD = EARTH_FIELD_G
BARO_PERIOD_US, MAG_PERIOD_US, BATT_PERIOD_US = 20000, 10000, 100000
BATT_V_NOISE, BATT_I_NOISE = 0.01, 0.05  # V, A (1-sigma)
# The simulated power module's sense pins, as ArduPilot SITL's: V / 10.1 and I / 17 (A/V), so
# ArduCopter's BATT_VOLT_MULT / BATT_AMP_PERVLT defaults read true values (AP_BattMonitor_Analog)
POWER_MODULE_VOLT_DIV, POWER_MODULE_AMP_PER_V = 10.1, 17.0

# deviate blocks in sdev: (start, length), a second of samples each
BARO_DEV, BARO_DEV_N = 0, 50
MAG_DEV, MAG_DEV_N = 50, 300
BATT_DEV, BATT_DEV_N = 350, 20
SDEV_SIZE = 370

# --- layout of s ---------------------------------------------------------------------------
BARO_NEXT, MAG_NEXT, BATT_NEXT = 0, 1, 2          # us: when each is next due
BARO_I, MAG_I, BATT_I = 3, 4, 5                   # the next deviate of each block
HOME_ALT, BARO_SIGMA, BARO_DRIFT = 6, 7, 8        # m, m, m/s
BARO_REF_SET, BARO_REF = 9, 10                    # the ground reference (0.0: the next sample)
BARO_ALT_AMSL, BARO_ALT = 11, 12                  # the last reading: AMSL and above the reference
MAG_SIGMA, MAG_ON, MAG_CAL_ON = 13, 14, 15        # gauss; compass enabled; a correction to apply
MAG_ROT, MAG_OFS, MAG_SCALE, MAG_SOFT = 16, 25, 28, 29   # rows (9), offsets G (3), scale, soft iron rows (9)
MAG_RAW, MAG_OUT = 38, 41                         # before and after the COMPASS_ corrections (3 each)
BATT_CAL_ON, BATT_CAL = 44, 45                    # BATT_VOLT_MULT, BATT_VLT_OFFSET, BATT_AMP_PERVLT, BATT_AMP_OFFSET
BATT_LAST_SET, BATT_LAST_US = 49, 50
BATT_V, BATT_A, BATT_MAH = 51, 52, 53             # the last reading
SIZE = 54

NEW_BARO, NEW_MAG, NEW_BATT = 1, 2, 4
REFILL_BARO, REFILL_MAG, REFILL_BATT = 8, 16, 32


# with numba, the suite's four arrays are views of one buffer, passed to sample_buffer: each
# array argument costs a kernel call ~0.25 us to unbox
IMU_DEV_TICKS = 400                               # the IMU's deviates: a second of ticks, 6 a tick
IMU_DEV_AT = imu_jit.SIZE
SLOW_AT = IMU_DEV_AT + 6 * IMU_DEV_TICKS
SDEV_AT = SLOW_AT + SIZE
BUFFER_SIZE = SDEV_AT + SDEV_SIZE


def new_state():
    return jit.new_state(SIZE)


def new_arrays():
    """(buffer, IMU state, IMU deviates, slow state, slow deviates): with numba the last four
    are views of the buffer; without, four lists and no buffer (None)."""
    k = imu_jit.new_state()
    if not jit.available():
        return None, k, jit.new_state(6 * IMU_DEV_TICKS), new_state(), jit.new_state(SDEV_SIZE)
    buf = np.zeros(BUFFER_SIZE)
    buf[:IMU_DEV_AT] = k
    return (buf, buf[:IMU_DEV_AT], buf[IMU_DEV_AT:SLOW_AT], buf[SLOW_AT:SDEV_AT], buf[SDEV_AT:])


@jit.helper
def _deviate(s, sdev, at, start, n, refill):
    """The next deviate of a block and the refill bit once the block is used up."""
    i = int(s[at])
    s[at] = i + 1
    return sdev[start + i], (refill if i + 1 == n else 0)



@jit.helper
def _baro(s, sdev, truth, time_us):
    g, used = _deviate(s, sdev, BARO_I, BARO_DEV, BARO_DEV_N, REFILL_BARO)
    alt = s[HOME_ALT] - truth[O_BODY + 2] + s[BARO_SIGMA] * g + s[BARO_DRIFT] * time_us * 1e-6
    if s[BARO_REF_SET] == 0.0:
        s[BARO_REF_SET], s[BARO_REF] = 1.0, alt
    s[BARO_ALT_AMSL], s[BARO_ALT] = alt, alt - s[BARO_REF]
    return NEW_BARO | used



@jit.helper
def _mul_rows(s, at, x, y, z):
    """The 3 x 3 rows at s[at:at+9] times (x, y, z)."""
    return (s[at] * x + s[at + 1] * y + s[at + 2] * z, s[at + 3] * x + s[at + 4] * y + s[at + 5] * z,
            s[at + 6] * x + s[at + 7] * y + s[at + 8] * z)



@jit.helper
def _mag(s, sdev, truth):
    """Earth field into the body frame plus noise (the raw field a calibration fits), then
    AP_Compass's rotate_field and correct_field (+ offsets, x scale, soft iron)."""
    r, sm = O_ROT, s[MAG_SIGMA]
    g0, u0 = _deviate(s, sdev, MAG_I, MAG_DEV, MAG_DEV_N, REFILL_MAG)
    g1, u1 = _deviate(s, sdev, MAG_I, MAG_DEV, MAG_DEV_N, REFILL_MAG)
    g2, u2 = _deviate(s, sdev, MAG_I, MAG_DEV, MAG_DEV_N, REFILL_MAG)
    x = truth[r] * _MN + truth[r + 3] * _ME + truth[r + 6] * _MD + sm * g0
    y = truth[r + 1] * _MN + truth[r + 4] * _ME + truth[r + 7] * _MD + sm * g1
    z = truth[r + 2] * _MN + truth[r + 5] * _ME + truth[r + 8] * _MD + sm * g2
    s[MAG_RAW], s[MAG_RAW + 1], s[MAG_RAW + 2] = x, y, z
    if s[MAG_ON] == 0.0:
        x = y = z = 0.0
    elif s[MAG_CAL_ON] != 0.0:
        x, y, z = _mul_rows(s, MAG_ROT, x, y, z)
        sc = s[MAG_SCALE]
        x, y, z = _mul_rows(s, MAG_SOFT, (x + s[MAG_OFS]) * sc, (y + s[MAG_OFS + 1]) * sc, (z + s[MAG_OFS + 2]) * sc)
    s[MAG_OUT], s[MAG_OUT + 1], s[MAG_OUT + 2] = x, y, z
    return NEW_MAG | u0 | u1 | u2



@jit.helper
def _batt(s, sdev, pack, time_us):
    """The analog monitor: mAh integrated from the last reading, then the pack's voltage and
    current with noise, through the (pin - offset) x multiplier calibration when set."""
    if s[BATT_LAST_SET] != 0.0:
        s[BATT_MAH] = s[BATT_MAH] + s[BATT_A] * (time_us - s[BATT_LAST_US]) / 3.6e6
    s[BATT_LAST_SET], s[BATT_LAST_US] = 1.0, time_us
    gv, u0 = _deviate(s, sdev, BATT_I, BATT_DEV, BATT_DEV_N, REFILL_BATT)
    gi, u1 = _deviate(s, sdev, BATT_I, BATT_DEV, BATT_DEV_N, REFILL_BATT)
    v = pack[VOLTAGE_V] + BATT_V_NOISE * gv
    i = pack[CURRENT_A] + BATT_I_NOISE * gi
    if s[BATT_CAL_ON] != 0.0:
        c = BATT_CAL
        v = (v / POWER_MODULE_VOLT_DIV - s[c + 1]) * s[c]
        i = (i / POWER_MODULE_AMP_PER_V - s[c + 3]) * s[c + 2]
    s[BATT_V], s[BATT_A] = v, i
    return NEW_BATT | u0 | u1



def _slow(s, sdev, truth, pack, time_us):
    """Baro, compass and battery monitor, each when due (on its period's grid); the NEW_ and
    REFILL_ bits of what happened."""
    done = 0
    if time_us >= s[BARO_NEXT]:
        s[BARO_NEXT] = time_us - time_us % BARO_PERIOD_US + BARO_PERIOD_US
        done |= _baro(s, sdev, truth, time_us)
    if time_us >= s[MAG_NEXT]:
        s[MAG_NEXT] = time_us - time_us % MAG_PERIOD_US + MAG_PERIOD_US
        done |= _mag(s, sdev, truth)
    if time_us >= s[BATT_NEXT]:
        s[BATT_NEXT] = time_us - time_us % BATT_PERIOD_US + BATT_PERIOD_US
        done |= _batt(s, sdev, pack, time_us)
    return done


slow = jit.kernel(_slow)


def _sample(k, dev, s, sdev, truth, pack, time_us):
    """The whole tick's sampling in one call: the IMU chain (imu_jit.sample) and the slower
    sensors (slow); the six IMU values and the bits of slow."""
    gx, gy, gz, ax, ay, az = imu_jit.sample(k, dev, truth)
    return gx, gy, gz, ax, ay, az, slow(s, sdev, truth, pack, time_us)


sample = jit.kernel(_sample)


def _sample_buffer(buf, plant_buf, time_us):
    """sample on the one buffer of new_arrays and the plant's (plant_jit.new_out: truth, k, pack)."""
    return sample(buf[:IMU_DEV_AT], buf[IMU_DEV_AT:SLOW_AT], buf[SLOW_AT:SDEV_AT], buf[SDEV_AT:],
                  plant_buf[:OUT_SIZE], plant_buf[PACK_AT:], time_us)


sample_buffer = jit.kernel(_sample_buffer)
