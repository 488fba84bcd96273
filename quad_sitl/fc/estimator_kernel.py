"""The estimator's per-tick arithmetic as one compiled kernel (quad_sitl.jit.kernel).

All persistent state lives in one flat float64 array (``new_state``; a list of Python floats
without numba, so the plain-Python path never produces numpy scalars): the scalars at the
indices below, then the lag history ring (HIST_LEN rows of HIST_W) and the ring of recent GPS
fixes for the attitude reference (FIX_LEN rows of FIX_W). ``step`` runs one tick in place and
returns what the Python side publishes. The arithmetic is that of the Python estimator it
replaced, operation for operation (tests/test_fc_golden.py is bit-exact with and without numba);
the filter itself is described in quad_sitl/fc/estimator.py. Gains are computed in Python
(``Estimator._load_params``) and stored here, so ``**`` keeps CPython's pow.
"""

from __future__ import annotations

import math

import numpy as np

from quad_sitl import jit
from quad_sitl.fc.land_detector import accel_filter_step
from quad_sitl.geo import ne_from_latlon

GRAVITY = 9.80665
# Magnetic declination of the home area (Madrid/Leganes 2026, estimate ~+0.4 deg), as
# ArduPilot's AP_Declination table would give; the same field as the simulated compass.
DECLINATION_RAD = math.atan2(0.0018, 0.258)
PI, TWO_PI = math.pi, 2.0 * math.pi
GYRO_BIAS_KI = 0.01  # rad/s of bias per rad of error per s (time constant ~ tens of s)
GYRO_BIAS_MAX = 0.3  # rad/s
BOOT_S = 1.0  # gyro calibration and fast convergence period
HIST_LEN = 512  # history ring (ticks): up to 1.27 s of GPS lag at 400 Hz
GPS_TIMEOUT_US = 1_000_000
ATT_SPAN_US = 650_000  # GPS velocity-change span for the attitude reference
NO_GPS_VEL_DECAY = 0.5  # 1/s

# --- scalar state indices ---
Q0 = 0  # quaternion q0..q3 (body FRD -> NED)
R11 = 4  # rotation matrix r11..r33, row-major
T_S, DT_US, ERR2 = 13, 14, 15  # time since init, last dt, filtered squared reference error
BIAS = 16  # gyro bias x, y, z
EP, EV = 19, 22  # held position / velocity errors n, e, d
BH = 25  # accel correction: x, y in the yaw frame, z earth
CP, CV = 28, 31  # corrections applied since start (position, velocity)
S_F = 34  # integral of earth-frame specific force n, e, d
POS, VEL = 37, 40  # pn pe pd, vn ve vd
N_TICKS = 43  # ticks stored in the history ring so far
INIT, GPS_INIT, GPS_OK, GPS_LAST_US = 44, 45, 46, 47
ATT_GPS, ATT_E = 48, 49  # GPS-referenced tilt error in use; held error (earth n, e)
CAL_SUM, CAL_COUNT, CAL_HAVE_FIRST, CAL_FIRST = 51, 54, 55, 56  # boot gyro calibration
KP, KYAW = 62, 63  # gains, written by Estimator._load_params
K1, K2, K3, KV1, KV2 = 64, 67, 70, 73, 76  # per axis n, e, d
LAG_US, GYR_CAL, USE_MAG = 79, 80, 81
HOME_LAT, HOME_LON = 82, 83  # the origin of pn, pe (84 unused)
FIX_HEAD, FIX_COUNT = 85, 86  # ring of recent fixes: oldest index, number held
# a new fix, written by the Python side on the (5 Hz) ticks that have one: pending flag, fix
# type, satellites, lat, lon (deg), vn, ve, vd (m/s); passing them every tick costs more
GPS_IN = 87
# this tick's outputs that the flight logger's pack kernel reads (step returns them too):
# roll, pitch, yaw (rad), bias-corrected gyro x, y, z (rad/s), earth-frame accel down (m/s/s)
OUT_EULER, OUT_GYRO, OUT_ACC_D = 95, 98, 101
N_SCALARS = 102
# history row: state minus corrections (pn pe pd vn ve vd), S (n e d), time the row is for
HIST_W = 10
HIST = N_SCALARS
# recent fix row: time matched, S at it, GPS vn ve vd. At SIM_GPS_HZ <= 20 and a 0.65 s span
# (plus a GPS_DELAY_MS change of <= 0.25 s) at most ~20 rows are live; 64 leaves margin.
FIX_W, FIX_LEN = 7, 64
FIX = HIST + HIST_LEN * HIST_W
STATE_LEN = FIX + FIX_LEN * FIX_W


def new_state(home_lat_deg, home_lon_deg):
    st = [0.0] * STATE_LEN
    st[Q0] = st[R11] = st[R11 + 4] = st[R11 + 8] = 1.0
    st[DT_US] = 2500.0
    st[HOME_LAT], st[HOME_LON] = home_lat_deg, home_lon_deg
    return np.array(st) if jit.available() else st


def _round_half_even(x):
    """int(round(x)) for a finite float, spelt so numba and CPython agree."""
    r = float(math.floor(x))
    d = x - r
    if d > 0.5 or (d == 0.5 and r % 2.0 == 1.0):
        r += 1.0
    return int(r)


round_half_even = jit.kernel(_round_half_even)


def _initialise(st, ax, ay, az, mx, my, mz, baro_alt_m):
    """First tick: attitude from the accelerometer (and compass heading), height from baro."""
    roll = math.atan2(-ay, -az) if (ay != 0.0 or az != 0.0) else 0.0
    pitch = math.atan2(ax, math.sqrt(ay * ay + az * az))
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    hx = cp * mx + sp * (sr * my + cr * mz)
    hy = cr * my - sr * mz
    yaw = math.atan2(-hy, hx) + DECLINATION_RAD if (hx != 0.0 or hy != 0.0) and st[USE_MAG] != 0.0 else 0.0
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    q0, q1, q2, q3 = (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                      cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)
    n = 1.0 / math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    q0, q1, q2, q3 = q0 * n, q1 * n, q2 * n, q3 * n
    store_q(st, q0, q1, q2, q3)
    st[POS + 2] = -baro_alt_m
    st[INIT] = 1.0


def _store_q(st, q0, q1, q2, q3):
    """Store a unit quaternion and its rotation matrix."""
    st[Q0], st[Q0 + 1], st[Q0 + 2], st[Q0 + 3] = q0, q1, q2, q3
    q00, q11, q22, q33 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
    q01, q02, q03, q12, q13, q23 = q0 * q1, q0 * q2, q0 * q3, q1 * q2, q1 * q3, q2 * q3
    st[R11], st[R11 + 1], st[R11 + 2] = q00 + q11 - q22 - q33, 2 * (q12 - q03), 2 * (q13 + q02)
    st[R11 + 3], st[R11 + 4], st[R11 + 5] = 2 * (q12 + q03), q00 - q11 + q22 - q33, 2 * (q23 - q01)
    st[R11 + 6], st[R11 + 7], st[R11 + 8] = 2 * (q13 - q02), 2 * (q23 + q01), q00 - q11 - q22 + q33


store_q = jit.kernel(_store_q)
initialise = jit.kernel(_initialise)


def _calibrate(st, gx, gy, gz, ax, ay, az):
    """Boot gyro calibration: mean gyro while still (gyro within 0.05 rad/s and accel
    within 0.5 m/s^2 of the first sample); any motion cancels it, as ArduPilot retries."""
    if st[CAL_COUNT] < 0.0:
        return
    c = CAL_FIRST
    if st[CAL_HAVE_FIRST] == 0.0:
        st[c], st[c + 1], st[c + 2], st[c + 3], st[c + 4], st[c + 5] = gx, gy, gz, ax, ay, az
        st[CAL_HAVE_FIRST] = 1.0
    if ((gx - st[c]) ** 2 + (gy - st[c + 1]) ** 2 + (gz - st[c + 2]) ** 2 > 0.0025
            or (ax - st[c + 3]) ** 2 + (ay - st[c + 4]) ** 2 + (az - st[c + 5]) ** 2 > 0.25):
        st[CAL_COUNT] = -1.0
        st[BIAS] = st[BIAS + 1] = st[BIAS + 2] = 0.0
        return
    st[CAL_SUM] += gx
    st[CAL_SUM + 1] += gy
    st[CAL_SUM + 2] += gz
    st[CAL_COUNT] += 1.0
    n = st[CAL_COUNT]
    st[BIAS], st[BIAS + 1], st[BIAS + 2] = st[CAL_SUM] / n, st[CAL_SUM + 1] / n, st[CAL_SUM + 2] / n


calibrate = jit.kernel(_calibrate)


def _gps_fix(st, time_us):
    """The new fix at GPS_IN: compare it with the state of GPS_DELAY_MS ago (history ring) and
    hold the position/velocity errors; derive the GPS attitude reference from the velocity change."""
    g = GPS_IN
    st[g] = 0.0
    if st[g + 1] < 3.0 or st[g + 2] < 6.0:
        return
    gps_lat_deg, gps_lon_deg, gvn, gve, gvd = st[g + 3], st[g + 4], st[g + 5], st[g + 6], st[g + 7]
    mpn, mpe = ne_from_latlon(st[HOME_LAT], st[HOME_LON], gps_lat_deg, gps_lon_deg)
    st[GPS_LAST_US] = time_us
    st[GPS_OK] = 1.0
    # history entry of GPS_DELAY_MS ago: entry j holds the state at frame j's time + dt,
    # entry n - 1 the state now
    n = int(st[N_TICKS])
    lag_us = st[LAG_US]
    lag_ticks = min(round_half_even(lag_us / max(st[DT_US], 1.0)), HIST_LEN - 1, n - 1)
    h = HIST + ((n - 1 - lag_ticks) % HIST_LEN) * HIST_W
    if n != 0 and st[GPS_INIT] != 0.0 and \
            (mpn - st[h] - st[CP]) ** 2 + (mpe - st[h + 1] - st[CP + 1]) ** 2 > 900.0:
        st[GPS_INIT] = 0.0  # > 30 m off: reset to the GPS, as the EKF does
    if st[GPS_INIT] == 0.0 or n == 0:
        lag_s = lag_us * 1e-6
        new_n, new_e = mpn + gvn * lag_s, mpe + gve * lag_s
        st[CP] += new_n - st[POS]
        st[CP + 1] += new_e - st[POS + 1]
        st[CV] += gvn - st[VEL]
        st[CV + 1] += gve - st[VEL + 1]
        st[POS], st[POS + 1], st[VEL], st[VEL + 1] = new_n, new_e, gvn, gve
        st[GPS_INIT] = 1.0
        st[FIX_HEAD] = st[FIX_COUNT] = 0.0
        return
    st[EP] = mpn - (st[h] + st[CP])
    st[EP + 1] = mpe - (st[h + 1] + st[CP + 1])
    st[EV] = gvn - (st[h + 3] + st[CV])
    st[EV + 1] = gve - (st[h + 4] + st[CV + 1])
    st[EV + 2] = gvd - (st[h + 5] + st[CV + 2])
    # attitude reference: velocity change over the longest span of recent fixes <= 0.65 s
    t_h = st[h + 9]
    head, count = int(st[FIX_HEAD]), int(st[FIX_COUNT])
    if count == FIX_LEN:  # never at the parameter limits (see FIX_LEN); keep the newest
        head, count = (head + 1) % FIX_LEN, count - 1
    r = FIX + ((head + count) % FIX_LEN) * FIX_W
    st[r], st[r + 1], st[r + 2], st[r + 3] = t_h, st[h + 6], st[h + 7], st[h + 8]
    st[r + 4], st[r + 5], st[r + 6] = gvn, gve, gvd
    count += 1
    while count != 0 and t_h - st[FIX + head * FIX_W] > ATT_SPAN_US:
        head, count = (head + 1) % FIX_LEN, count - 1
    st[FIX_HEAD], st[FIX_COUNT] = head, count
    p = FIX + head * FIX_W
    T = (t_h - st[p]) * 1e-6
    if T < 0.1:
        return  # too short a span: keep the held error (or none yet)
    # measured: integral of R f over the interval; expected: dv - g T (NED)
    mn, me, md = st[h + 6] - st[p + 1], st[h + 7] - st[p + 2], st[h + 8] - st[p + 3]
    xn, xe, xd = gvn - st[p + 4], gve - st[p + 5], gvd - st[p + 6] - GRAVITY * T
    nm = math.sqrt(mn * mn + me * me + md * md)
    nx = math.sqrt(xn * xn + xe * xe + xd * xd)
    if nm < 1e-6 or nx < 1e-6:
        return
    s = 1.0 / (nm * nx)  # tilt part of (measured x expected) / norms; down part is yaw
    st[ATT_E], st[ATT_E + 1] = (me * xd - md * xe) * s, (md * xn - mn * xd) * s
    st[ATT_GPS] = 1.0


gps_fix = jit.kernel(_gps_fix)


def _gps_lost(st):
    st[GPS_OK] = st[ATT_GPS] = st[GPS_INIT] = 0.0
    st[FIX_HEAD] = st[FIX_COUNT] = 0.0
    st[EP] = st[EP + 1] = 0.0
    st[EV] = st[EV + 1] = st[EV + 2] = 0.0


gps_lost = jit.kernel(_gps_lost)


def _step(st, dt_s, time_us, gx, gy, gz, ax, ay, az, mx, my, mz, baro_new, baro_alt_m):
    """One tick in place (a new GPS fix, if any, already at GPS_IN). Returns (q0, q1, q2, q3, roll, pitch, yaw, gyro_x, gyro_y, gyro_z,
    pn, pe, pd, vn, ve, vd, alt_m, climb_m_s, accel_ef_z, healthy, gps_ok)."""
    if st[INIT] == 0.0:
        initialise(st, ax, ay, az, mx, my, mz, baro_alt_m)
    t_s = st[T_S] + dt_s
    st[T_S] = t_s
    dt_us = dt_s * 1e6
    st[DT_US] = dt_us
    boot = t_s < BOOT_S
    r11, r12, r13 = st[R11], st[R11 + 1], st[R11 + 2]
    r21, r22, r23 = st[R11 + 3], st[R11 + 4], st[R11 + 5]
    r31, r32, r33 = st[R11 + 6], st[R11 + 7], st[R11 + 8]

    # --- attitude: reference errors (body frame) ---
    if st[ATT_GPS] != 0.0 and not boot:
        en, ee = st[ATT_E], st[ATT_E + 1]
        ex, ey, ez = r11 * en + r21 * ee, r12 * en + r22 * ee, r13 * en + r23 * ee
    else:
        na = math.sqrt(ax * ax + ay * ay + az * az)
        w = 1.0 - 10.0 * abs(na / GRAVITY - 1.0)
        if w > 0.0:
            w /= na  # e = (a/|a|) x (-(r31, r32, r33)) * w
            ex, ey, ez = (az * r32 - ay * r33) * w, (ax * r33 - az * r31) * w, (ay * r31 - ax * r32) * w
        else:
            ex = ey = ez = 0.0
    err2 = st[ERR2] + 0.01 * (ex * ex + ey * ey + ez * ez - st[ERR2])
    st[ERR2] = err2
    kp, kyaw = st[KP], st[KYAW]
    if boot:
        kp, kyaw = kp * 10.0, kyaw * 10.0
        if st[GYR_CAL] != 0.0:
            calibrate(st, gx, gy, gz, ax, ay, az)
    if st[USE_MAG] != 0.0 and (mx != 0.0 or my != 0.0 or mz != 0.0):
        y = DECLINATION_RAD - math.atan2(r21 * mx + r22 * my + r23 * mz, r11 * mx + r12 * my + r13 * mz)
        y = (y + PI) % TWO_PI - PI
        ex += y * r31
        ey += y * r32
        ez += y * r33
    else:
        y = 0.0
    if not boot:
        ki = GYRO_BIAS_KI * dt_s
        bx = st[BIAS] - ki * ex
        by = st[BIAS + 1] - ki * ey
        bz = st[BIAS + 2] - ki * ez
        m = GYRO_BIAS_MAX
        st[BIAS] = m if bx > m else -m if bx < -m else bx
        st[BIAS + 1] = m if by > m else -m if by < -m else by
        st[BIAS + 2] = m if bz > m else -m if bz < -m else bz
    gx -= st[BIAS]
    gy -= st[BIAS + 1]
    gz -= st[BIAS + 2]
    yk = (kyaw - kp) * y  # yaw part gets kyaw instead of kp
    wx = gx + kp * ex + yk * r31
    wy = gy + kp * ey + yk * r32
    wz = gz + kp * ez + yk * r33
    h = 0.5 * dt_s
    q0, q1, q2, q3 = st[Q0], st[Q0 + 1], st[Q0 + 2], st[Q0 + 3]
    # q + h * Omega(w) q, normalised; rotation matrix; Euler angles
    q0, q1, q2, q3 = (q0 + h * (-q1 * wx - q2 * wy - q3 * wz), q1 + h * (q0 * wx + q2 * wz - q3 * wy),
                      q2 + h * (q0 * wy - q1 * wz + q3 * wx), q3 + h * (q0 * wz + q1 * wy - q2 * wx))
    n = 1.0 / math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    q0, q1, q2, q3 = q0 * n, q1 * n, q2 * n, q3 * n
    store_q(st, q0, q1, q2, q3)
    r11, r12, r13 = st[R11], st[R11 + 1], st[R11 + 2]
    r21, r22, r23 = st[R11 + 3], st[R11 + 4], st[R11 + 5]
    r31, r32, r33 = st[R11 + 6], st[R11 + 7], st[R11 + 8]
    roll = math.atan2(r32, r33)
    pitch = math.asin(-1.0 if r31 > 1.0 else 1.0 if r31 < -1.0 else -r31)
    yaw = math.atan2(r21, r11)

    # --- navigation ---
    fn = r11 * ax + r12 * ay + r13 * az
    fe = r21 * ax + r22 * ay + r23 * az
    fd = r31 * ax + r32 * ay + r33 * az
    st[S_F] += fn * dt_s
    st[S_F + 1] += fe * dt_s
    st[S_F + 2] += fd * dt_s
    if baro_new:
        st[EP + 2] = -baro_alt_m - st[POS + 2]
    if st[GPS_IN] != 0.0:
        gps_fix(st, time_us)
    elif st[GPS_OK] != 0.0 and time_us - st[GPS_LAST_US] > GPS_TIMEOUT_US:
        gps_lost(st)
    cyaw, syaw = r11, r21  # yaw-frame axes, good to cos(pitch)
    n = math.sqrt(cyaw * cyaw + syaw * syaw)
    if n > 1e-6:
        cyaw, syaw = cyaw / n, syaw / n
    gps_ok = st[GPS_OK] != 0.0
    if gps_ok:
        pn_, pe_ = st[EP], st[EP + 1]
        vn_, ve_ = st[EV], st[EV + 1]
        st[BH] += (st[K3] * (pn_ * cyaw + pe_ * syaw) + st[KV2] * (vn_ * cyaw + ve_ * syaw)) * dt_s
        st[BH + 1] += (st[K3 + 1] * (pe_ * cyaw - pn_ * syaw) + st[KV2 + 1] * (ve_ * cyaw - vn_ * syaw)) * dt_s
        dvn, dve = (st[K2] * pn_ + st[KV1] * vn_) * dt_s, (st[K2 + 1] * pe_ + st[KV1 + 1] * ve_) * dt_s
        dpn, dpe = st[K1] * pn_ * dt_s, st[K1 + 1] * pe_ * dt_s
    else:
        dvn, dve = -NO_GPS_VEL_DECAY * st[VEL] * dt_s, -NO_GPS_VEL_DECAY * st[VEL + 1] * dt_s
        dpn = dpe = 0.0
    pd_, vd_ = st[EP + 2], st[EV + 2]
    st[BH + 2] += (st[K3 + 2] * pd_ + st[KV2 + 2] * vd_) * dt_s
    dvd, dpd = (st[K2 + 2] * pd_ + st[KV1 + 2] * vd_) * dt_s, st[K1 + 2] * pd_ * dt_s
    cpn, cpe, cpd = st[CP] + dpn, st[CP + 1] + dpe, st[CP + 2] + dpd
    cvn, cve, cvd = st[CV] + dvn, st[CV + 1] + dve, st[CV + 2] + dvd
    st[CP], st[CP + 1], st[CP + 2], st[CV], st[CV + 1], st[CV + 2] = cpn, cpe, cpd, cvn, cve, cvd
    b0, b1 = st[BH], st[BH + 1]
    an = fn + b0 * cyaw - b1 * syaw
    ae = fe + b0 * syaw + b1 * cyaw
    ad = fd + GRAVITY + st[BH + 2]
    vn, ve, vd = st[VEL] + dvn, st[VEL + 1] + dve, st[VEL + 2] + dvd
    pn = st[POS] + (dpn + (vn + 0.5 * an * dt_s) * dt_s)
    pe = st[POS + 1] + (dpe + (ve + 0.5 * ae * dt_s) * dt_s)
    pd = st[POS + 2] + (dpd + (vd + 0.5 * ad * dt_s) * dt_s)
    vn, ve, vd = vn + an * dt_s, ve + ae * dt_s, vd + ad * dt_s
    st[POS], st[POS + 1], st[POS + 2], st[VEL], st[VEL + 1], st[VEL + 2] = pn, pe, pd, vn, ve, vd
    ticks = int(st[N_TICKS])
    r = HIST + (ticks % HIST_LEN) * HIST_W
    st[r], st[r + 1], st[r + 2] = pn - cpn, pe - cpe, pd - cpd
    st[r + 3], st[r + 4], st[r + 5] = vn - cvn, ve - cve, vd - cvd
    st[r + 6], st[r + 7], st[r + 8], st[r + 9] = st[S_F], st[S_F + 1], st[S_F + 2], time_us + dt_us
    st[N_TICKS] = ticks + 1
    healthy = t_s >= BOOT_S and err2 < 0.01
    st[OUT_EULER], st[OUT_EULER + 1], st[OUT_EULER + 2] = roll, pitch, yaw
    st[OUT_GYRO], st[OUT_GYRO + 1], st[OUT_GYRO + 2], st[OUT_ACC_D] = gx, gy, gz, ad
    return (q0, q1, q2, q3, roll, pitch, yaw, gx, gy, gz, pn, pe, pd, vn, ve, vd, -pd, -vd, ad,
            healthy, gps_ok)


step = jit.helper(_step)


def _step_and_accel_lpf(st, lpf, lpf_alpha, dt_s, time_us, gx, gy, gz, ax, ay, az, mx, my, mz, baro_new,
                        baro_alt_m):
    """``step``, then the land detector's low-pass filter ``lpf`` (its own state, filter factor
    ``lpf_alpha``) of the earth-frame acceleration at the new attitude, as ArduCopter's land
    detector filters ahrs.get_accel_ef(): one compiled call. Returns step's outputs and the
    filtered length."""
    r = step(st, dt_s, time_us, gx, gy, gz, ax, ay, az, mx, my, mz, baro_new, baro_alt_m)
    return r + (accel_filter_step(lpf, lpf_alpha, r[0], r[1], r[2], r[3], ax, ay, az),)


step_and_accel_lpf = jit.kernel(_step_and_accel_lpf)
