"""Attitude and position estimator (the emulator's stand-in for ArduPilot's AHRS/EKF).

Attitude: a Mahony complementary filter on a quaternion (body FRD -> NED). The gyro is
integrated; roll/pitch are pulled toward the gravity direction seen by the accelerometer,
yaw toward the tilt-compensated compass heading (about the earth vertical only, so the
compass never disturbs roll/pitch). An integral term learns the gyro bias slowly, after
an INS_GYR_CAL-style boot calibration (mean gyro over the first second).
  * Without GPS the reference is gravity alone: the accelerometer direction (its gain is
    cut as |acc| leaves g, zero at 10 % off). A thrust-only quad's accelerometer points
    along body z whatever the tilt, so sustained tilt without GPS decays toward level.
  * With GPS (as ArduPilot's DCM): the reference is the specific force implied by the GPS
    velocity change between two fixes, dv/dt - g, compared with the accelerometer
    integrated in the earth frame over the same (lag-aligned) interval. That keeps the
    attitude right in sustained manoeuvres, where a quad's accelerometer reads only thrust.

Position/velocity: per axis the 3rd-order complementary filter of ArduPilot's
AP_InertialNav (k1 = 3/tc, k2 = 3/tc^2, k3 = 1/tc^3; INAV_TC_XY 2.5 s, INAV_TC_Z 5 s),
driven by earth-frame acceleration (body accel rotated by the estimate, plus gravity)
and corrected with baro altitude (vertical, no lag) and GPS position and velocity
(horizontal; GPS vertical velocity too). GPS is compared with the estimate of GPS_DELAY_MS
ago from a history ring; corrections made since then are added back (AP_InertialNav's
hist + correction trick). Errors are held between measurements and applied every tick, so
the outputs do not jump. The accel-correction state (accelerometer bias, and what tilt
error leaves in the horizontal) is kept in the yaw-rotated frame horizontally.
Without GPS the horizontal velocity relaxes to zero (like EKF3's constant-position mode).
"""

from __future__ import annotations

import math

from mavlink_defs.params import BY_NAME

GRAVITY = 9.80665
EARTH_RADIUS_M = 6378137.0
DEG_PER_M_LAT = 180.0 / (math.pi * EARTH_RADIUS_M)
# Magnetic declination of the home area (Madrid/Leganes 2026, estimate ~+0.4 deg), as
# ArduPilot's AP_Declination table would give; the same field as the simulated compass.
DECLINATION_RAD = math.atan2(0.0018, 0.258)
PI, TWO_PI = math.pi, 2.0 * math.pi
_sqrt, _atan2, _asin = math.sqrt, math.atan2, math.asin

# Parameters read: AHRS_RP_P, AHRS_YAW_P (1/s), INAV_TC_XY, INAV_TC_Z (s), GPS_DELAY_MS
# (0 = the receiver default, RECEIVER_LAG_MS), INS_GYR_CAL, COMPASS_USE. A name the params
# object lacks takes the mavlink_defs table default.
RECEIVER_LAG_MS = 100.0  # the simulated receiver's SIM_GPS_LAG_MS default
GYRO_BIAS_KI = 0.01  # rad/s of bias per rad of error per s (time constant ~ tens of s)
GYRO_BIAS_MAX = 0.3  # rad/s
BOOT_S = 1.0  # gyro calibration and fast convergence period
HIST_LEN = 512  # history ring (ticks): up to 1.27 s of GPS lag at 400 Hz
GPS_TIMEOUT_US = 1_000_000
ATT_SPAN_US = 650_000  # GPS velocity-change span for the attitude reference
NO_GPS_VEL_DECAY = 0.5  # 1/s


def _param(params, name):
    try:
        v = params.get(name) if (not hasattr(params, "__contains__") or name in params) else None
    except (KeyError, LookupError):
        v = None
    return float(BY_NAME[name].default if v is None else v)


class Estimator:
    # CPython 3.11 keeps more than 30 instance attributes in a plain dict (slower loads and
    # stores); the attributes set in __init__ are slots. __dict__ stays for anything else.
    __slots__ = ("params", "home_lat_deg", "home_lon_deg", "home_alt_m", "_deg_per_m_lon", "roll", "pitch",
                 "yaw", "q0", "q1", "q2", "q3", "gyro_x", "gyro_y", "gyro_z", "pn", "pe", "pd", "vn", "ve", "vd",
                 "alt_m", "climb_m_s", "accel_ef_z", "healthy", "gps_ok", "lat_deg", "lon_deg", "bias_x",
                 "bias_y", "bias_z", "_R", "_init", "_t_s", "_cal", "_dt_us", "_err2", "_ep", "_ev", "_bh",
                 "_cp", "_cv", "_S", "_hist", "_n", "_gps_init", "_gps_last_us", "_gps_prev", "_att_e",
                 "_att_gps", "_pver", "_kp", "_kyaw", "_k1", "_k2", "_k3", "_kv1", "_kv2", "_lag_us", "_gyr_cal",
                 "_use_mag", "__dict__")

    def __init__(self, params, home_lat_deg, home_lon_deg, home_alt_m):
        self.params = params
        self.home_lat_deg, self.home_lon_deg, self.home_alt_m = home_lat_deg, home_lon_deg, home_alt_m
        self._deg_per_m_lon = DEG_PER_M_LAT / math.cos(math.radians(home_lat_deg))
        self.roll = self.pitch = self.yaw = 0.0
        self.q0, self.q1, self.q2, self.q3 = 1.0, 0.0, 0.0, 0.0
        self.gyro_x = self.gyro_y = self.gyro_z = 0.0
        self.pn = self.pe = self.pd = self.vn = self.ve = self.vd = 0.0
        self.alt_m = self.climb_m_s = self.accel_ef_z = 0.0
        self.healthy = self.gps_ok = False
        self.lat_deg, self.lon_deg = home_lat_deg, home_lon_deg
        self.bias_x = self.bias_y = self.bias_z = 0.0
        self._R = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        self._init = False
        self._t_s = 0.0  # time since init
        self._cal = [0.0, 0.0, 0.0, 0, None]  # gyro sums, count (-1 = moved), first sample
        self._dt_us = 2500.0
        self._err2 = 0.0  # filtered squared accel-reference error
        # nav: held measurement errors, accel corrections, cumulative corrections, history
        self._ep = [0.0, 0.0, 0.0]  # position error n, e, d
        self._ev = [0.0, 0.0, 0.0]  # velocity error n, e, d
        self._bh = [0.0, 0.0, 0.0]  # accel correction: x, y in the yaw frame, z earth
        self._cp = [0.0, 0.0, 0.0]  # corrections applied since start (position)
        self._cv = [0.0, 0.0, 0.0]  # (velocity)
        self._S = [0.0, 0.0, 0.0]  # integral of earth-frame specific force
        self._hist = [None] * HIST_LEN
        self._n = 0
        self._gps_init = False
        self._gps_last_us = None
        self._gps_prev = []  # recent fixes: (state time matched, S at it, vn, ve, vd)
        self._att_e = (0.0, 0.0)  # held GPS-referenced tilt error (earth n, e)
        self._att_gps = False
        self._pver = object()
        self._load_params()

    def _load_params(self):
        p = self.params
        self._pver = getattr(p, "version", None)
        self._kp = _param(p, "AHRS_RP_P")
        self._kyaw = _param(p, "AHRS_YAW_P")
        tc, tz = max(_param(p, "INAV_TC_XY"), 0.1), max(_param(p, "INAV_TC_Z"), 0.1)
        # position error gains (AP_InertialNav), velocity error gains (ours), per axis n, e, d
        self._k1, self._k2, self._k3 = (3 / tc, 3 / tc, 3 / tz), (3 / tc**2, 3 / tc**2, 3 / tz**2), \
            (1 / tc**3, 1 / tc**3, 1 / tz**3)
        self._kv1, self._kv2 = (2 / tc, 2 / tc, 1 / tz), (1 / tc**2, 1 / tc**2, 0.5 / tz**2)
        self._lag_us = (_param(p, "GPS_DELAY_MS") or RECEIVER_LAG_MS) * 1000.0
        self._gyr_cal = _param(p, "INS_GYR_CAL") >= 0.5
        self._use_mag = _param(p, "COMPASS_USE") >= 0.5

    # --- initialisation ----------------------------------------------------------------
    def _initialise(self, f):
        ax, ay, az = f.acc_x, f.acc_y, f.acc_z
        roll = math.atan2(-ay, -az) if (ay or az) else 0.0
        pitch = math.atan2(ax, math.sqrt(ay * ay + az * az))
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        mx, my, mz = f.mag_x, f.mag_y, f.mag_z
        hx = cp * mx + sp * (sr * my + cr * mz)
        hy = cr * my - sr * mz
        yaw = math.atan2(-hy, hx) + DECLINATION_RAD if (hx or hy) and self._use_mag else 0.0
        cr, sr = math.cos(roll / 2), math.sin(roll / 2)
        cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
        cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
        self._set_q(cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                    cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)
        self.pd = -f.baro_alt_m
        self._init = True

    def _calibrate(self, gx, gy, gz, ax, ay, az):
        """Boot gyro calibration: mean gyro while still (gyro within 0.05 rad/s and accel
        within 0.5 m/s^2 of the first sample); any motion cancels it, as ArduPilot retries."""
        c = self._cal
        if c[3] < 0:
            return
        if c[4] is None:
            c[4] = (gx, gy, gz, ax, ay, az)
        g0x, g0y, g0z, a0x, a0y, a0z = c[4]
        if ((gx - g0x) ** 2 + (gy - g0y) ** 2 + (gz - g0z) ** 2 > 0.0025
                or (ax - a0x) ** 2 + (ay - a0y) ** 2 + (az - a0z) ** 2 > 0.25):
            c[3] = -1
            self.bias_x = self.bias_y = self.bias_z = 0.0
            return
        c[0] += gx
        c[1] += gy
        c[2] += gz
        c[3] += 1
        self.bias_x, self.bias_y, self.bias_z = c[0] / c[3], c[1] / c[3], c[2] / c[3]

    def _set_q(self, q0, q1, q2, q3):
        n = 1.0 / math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        q0, q1, q2, q3 = q0 * n, q1 * n, q2 * n, q3 * n
        self.q0, self.q1, self.q2, self.q3 = q0, q1, q2, q3
        q00, q11, q22, q33 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
        q01, q02, q03, q12, q13, q23 = q0 * q1, q0 * q2, q0 * q3, q1 * q2, q1 * q3, q2 * q3
        r31, r32, r33 = 2 * (q13 - q02), 2 * (q23 + q01), q00 - q11 - q22 + q33
        r11, r21 = q00 + q11 - q22 - q33, 2 * (q12 + q03)
        self._R = (r11, 2 * (q12 - q03), 2 * (q13 + q02), r21, q00 - q11 + q22 - q33, 2 * (q23 - q01),
                   r31, r32, r33)
        self.roll = math.atan2(r32, r33)
        self.pitch = math.asin(-1.0 if r31 > 1.0 else 1.0 if r31 < -1.0 else -r31)
        self.yaw = math.atan2(r21, r11)

    # --- one tick ------------------------------------------------------------------------
    def update(self, frame, dt_s):
        # 400 Hz: _set_q is inlined below (same arithmetic) and math functions are module
        # locals; the steps are those of the description at the top of the file.
        if getattr(self.params, "version", None) != self._pver:
            self._load_params()
        f = frame
        if not self._init:
            self._initialise(f)
        self._t_s = t_s = self._t_s + dt_s
        self._dt_us = dt_s * 1e6
        boot = t_s < BOOT_S
        r11, r12, r13, r21, r22, r23, r31, r32, r33 = self._R
        gx, gy, gz = f.gyro_x, f.gyro_y, f.gyro_z
        ax, ay, az = f.acc_x, f.acc_y, f.acc_z

        # --- attitude: reference errors (body frame) ---
        if self._att_gps and not boot:
            en, ee = self._att_e
            ex, ey, ez = r11 * en + r21 * ee, r12 * en + r22 * ee, r13 * en + r23 * ee
        else:
            na = _sqrt(ax * ax + ay * ay + az * az)
            w = 1.0 - 10.0 * abs(na / GRAVITY - 1.0)
            if w > 0.0:
                w /= na  # e = (a/|a|) x (-(r31, r32, r33)) * w
                ex, ey, ez = (az * r32 - ay * r33) * w, (ax * r33 - az * r31) * w, (ay * r31 - ax * r32) * w
            else:
                ex = ey = ez = 0.0
        self._err2 = err2 = self._err2 + 0.01 * (ex * ex + ey * ey + ez * ez - self._err2)
        kp, kyaw = self._kp, self._kyaw
        if boot:
            kp, kyaw = kp * 10.0, kyaw * 10.0
            if self._gyr_cal:
                self._calibrate(gx, gy, gz, ax, ay, az)
        mx, my, mz = f.mag_x, f.mag_y, f.mag_z
        if self._use_mag and (mx or my or mz):
            y = DECLINATION_RAD - _atan2(r21 * mx + r22 * my + r23 * mz, r11 * mx + r12 * my + r13 * mz)
            y = (y + PI) % TWO_PI - PI
            ex += y * r31
            ey += y * r32
            ez += y * r33
        else:
            y = 0.0
        if not boot:
            ki = GYRO_BIAS_KI * dt_s
            bx = self.bias_x - ki * ex
            by = self.bias_y - ki * ey
            bz = self.bias_z - ki * ez
            m = GYRO_BIAS_MAX
            self.bias_x = m if bx > m else -m if bx < -m else bx
            self.bias_y = m if by > m else -m if by < -m else by
            self.bias_z = m if bz > m else -m if bz < -m else bz
        gx -= self.bias_x
        gy -= self.bias_y
        gz -= self.bias_z
        self.gyro_x, self.gyro_y, self.gyro_z = gx, gy, gz
        yk = (kyaw - kp) * y  # yaw part gets kyaw instead of kp
        wx = gx + kp * ex + yk * r31
        wy = gy + kp * ey + yk * r32
        wz = gz + kp * ez + yk * r33
        h = 0.5 * dt_s
        q0, q1, q2, q3 = self.q0, self.q1, self.q2, self.q3
        # _set_q(q + h * Omega(w) q): normalise, rotation matrix, Euler angles
        q0, q1, q2, q3 = (q0 + h * (-q1 * wx - q2 * wy - q3 * wz), q1 + h * (q0 * wx + q2 * wz - q3 * wy),
                          q2 + h * (q0 * wy - q1 * wz + q3 * wx), q3 + h * (q0 * wz + q1 * wy - q2 * wx))
        n = 1.0 / _sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        q0, q1, q2, q3 = q0 * n, q1 * n, q2 * n, q3 * n
        self.q0, self.q1, self.q2, self.q3 = q0, q1, q2, q3
        q00, q11, q22, q33 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
        q01, q02, q03, q12, q13, q23 = q0 * q1, q0 * q2, q0 * q3, q1 * q2, q1 * q3, q2 * q3
        r31, r32, r33 = 2 * (q13 - q02), 2 * (q23 + q01), q00 - q11 - q22 + q33
        r11, r21 = q00 + q11 - q22 - q33, 2 * (q12 + q03)
        r12, r13, r22, r23 = 2 * (q12 - q03), 2 * (q13 + q02), q00 - q11 + q22 - q33, 2 * (q23 - q01)
        self._R = (r11, r12, r13, r21, r22, r23, r31, r32, r33)
        self.roll = _atan2(r32, r33)
        self.pitch = _asin(-1.0 if r31 > 1.0 else 1.0 if r31 < -1.0 else -r31)
        self.yaw = _atan2(r21, r11)

        # --- navigation ---
        fn = r11 * ax + r12 * ay + r13 * az
        fe = r21 * ax + r22 * ay + r23 * az
        fd = r31 * ax + r32 * ay + r33 * az
        S = self._S
        S[0] += fn * dt_s
        S[1] += fe * dt_s
        S[2] += fd * dt_s
        if f.baro_new:
            self._ep[2] = -f.baro_alt_m - self.pd
        if f.gps_new:
            self._gps_fix(f)
        elif self.gps_ok and f.time_us - self._gps_last_us > GPS_TIMEOUT_US:
            self._gps_lost()
        cyaw, syaw = r11, r21  # yaw-frame axes, good to cos(pitch)
        n = _sqrt(cyaw * cyaw + syaw * syaw)
        if n > 1e-6:
            cyaw, syaw = cyaw / n, syaw / n
        ep, ev, bh, cp, cv = self._ep, self._ev, self._bh, self._cp, self._cv
        k1, k2, k3, kv1, kv2 = self._k1, self._k2, self._k3, self._kv1, self._kv2
        if self.gps_ok:
            pn_, pe_ = ep[0], ep[1]
            vn_, ve_ = ev[0], ev[1]
            bh[0] += (k3[0] * (pn_ * cyaw + pe_ * syaw) + kv2[0] * (vn_ * cyaw + ve_ * syaw)) * dt_s
            bh[1] += (k3[1] * (pe_ * cyaw - pn_ * syaw) + kv2[1] * (ve_ * cyaw - vn_ * syaw)) * dt_s
            dvn, dve = (k2[0] * pn_ + kv1[0] * vn_) * dt_s, (k2[1] * pe_ + kv1[1] * ve_) * dt_s
            dpn, dpe = k1[0] * pn_ * dt_s, k1[1] * pe_ * dt_s
        else:
            dvn, dve = -NO_GPS_VEL_DECAY * self.vn * dt_s, -NO_GPS_VEL_DECAY * self.ve * dt_s
            dpn = dpe = 0.0
        pd_, vd_ = ep[2], ev[2]
        bh[2] += (k3[2] * pd_ + kv2[2] * vd_) * dt_s
        dvd, dpd = (k2[2] * pd_ + kv1[2] * vd_) * dt_s, k1[2] * pd_ * dt_s
        cp[0] += dpn
        cp[1] += dpe
        cp[2] += dpd
        cv[0] += dvn
        cv[1] += dve
        cv[2] += dvd
        b0, b1 = bh[0], bh[1]
        an = fn + b0 * cyaw - b1 * syaw
        ae = fe + b0 * syaw + b1 * cyaw
        ad = fd + GRAVITY + bh[2]
        vn, ve, vd = self.vn + dvn, self.ve + dve, self.vd + dvd
        self.pn = pn = self.pn + (dpn + (vn + 0.5 * an * dt_s) * dt_s)
        self.pe = pe = self.pe + (dpe + (ve + 0.5 * ae * dt_s) * dt_s)
        self.pd = pd = self.pd + (dpd + (vd + 0.5 * ad * dt_s) * dt_s)
        self.vn, self.ve, self.vd = vn, ve, vd = vn + an * dt_s, ve + ae * dt_s, vd + ad * dt_s
        n = self._n
        self._hist[n % HIST_LEN] = (pn - cp[0], pe - cp[1], pd - cp[2], vn - cv[0], ve - cv[1], vd - cv[2],
                                    S[0], S[1], S[2], f.time_us + self._dt_us)
        self._n = n + 1
        self.accel_ef_z = ad
        self.alt_m = -pd
        self.climb_m_s = -vd
        self.lat_deg = self.home_lat_deg + pn * DEG_PER_M_LAT
        self.lon_deg = self.home_lon_deg + pe * self._deg_per_m_lon
        self.healthy = t_s >= BOOT_S and err2 < 0.01

    # --- GPS -----------------------------------------------------------------------------
    def _gps_fix(self, f):
        if f.gps_fix < 3 or f.gps_num_sats < 6:
            return
        mpn = (f.gps_lat_deg - self.home_lat_deg) / DEG_PER_M_LAT
        mpe = (f.gps_lon_deg - self.home_lon_deg) / self._deg_per_m_lon
        gvn, gve, gvd = f.gps_vn, f.gps_ve, f.gps_vd
        self._gps_last_us = f.time_us
        self.gps_ok = True
        # history entry of GPS_DELAY_MS ago: entry j holds the state at frame j's time + dt,
        # entry n - 1 the state now
        lag_ticks = min(int(round(self._lag_us / max(self._dt_us, 1.0))), HIST_LEN - 1, self._n - 1)
        h = self._hist[(self._n - 1 - lag_ticks) % HIST_LEN] if self._n else None
        cp, cv = self._cp, self._cv
        if h is not None and self._gps_init and (mpn - h[0] - cp[0]) ** 2 + (mpe - h[1] - cp[1]) ** 2 > 900.0:
            self._gps_init = False  # > 30 m off: reset to the GPS, as the EKF does
        if not self._gps_init or h is None:
            lag_s = self._lag_us * 1e-6
            new = (mpn + gvn * lag_s, mpe + gve * lag_s)
            cp[0] += new[0] - self.pn
            cp[1] += new[1] - self.pe
            cv[0] += gvn - self.vn
            cv[1] += gve - self.ve
            self.pn, self.pe, self.vn, self.ve = new[0], new[1], gvn, gve
            self._gps_init = True
            self._gps_prev = []
            return
        ep, ev = self._ep, self._ev
        ep[0] = mpn - (h[0] + cp[0])
        ep[1] = mpe - (h[1] + cp[1])
        ev[0] = gvn - (h[3] + cv[0])
        ev[1] = gve - (h[4] + cv[1])
        ev[2] = gvd - (h[5] + cv[2])
        # attitude reference: velocity change over the longest span of recent fixes <= 0.65 s
        hist = self._gps_prev
        hist.append((h[9], h[6], h[7], h[8], gvn, gve, gvd))
        while hist and h[9] - hist[0][0] > ATT_SPAN_US:
            del hist[0]
        prev = hist[0]
        T = (h[9] - prev[0]) * 1e-6
        if T < 0.1:
            return  # too short a span: keep the held error (or none yet)
        # measured: integral of R f over the interval; expected: dv - g T (NED)
        mn, me, md = h[6] - prev[1], h[7] - prev[2], h[8] - prev[3]
        xn, xe, xd = gvn - prev[4], gve - prev[5], gvd - prev[6] - GRAVITY * T
        nm = math.sqrt(mn * mn + me * me + md * md)
        nx = math.sqrt(xn * xn + xe * xe + xd * xd)
        if nm < 1e-6 or nx < 1e-6:
            return
        s = 1.0 / (nm * nx)  # tilt part of (measured x expected) / norms; down part is yaw
        self._att_e = ((me * xd - md * xe) * s, (md * xn - mn * xd) * s)
        self._att_gps = True

    def _gps_lost(self):
        self.gps_ok = False
        self._att_gps = False
        self._gps_init = False
        self._gps_prev = []
        self._ep[0] = self._ep[1] = 0.0
        self._ev[0] = self._ev[1] = self._ev[2] = 0.0
