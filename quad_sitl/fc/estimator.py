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

The arithmetic runs in one compiled kernel per tick (quad_sitl/fc/estimator_kernel.py), on a
float64 state array; this class loads the parameters and publishes the outputs as attributes.
"""

from __future__ import annotations

import numpy as np

from mavlink_defs.params import group
from quad_sitl.fc import estimator_kernel as k
from quad_sitl.fc.estimator_kernel import DECLINATION_RAD
from quad_sitl.geo import latlon_from_ne

__all__ = ["DECLINATION_RAD", "Estimator"]

# Parameters read: AHRS_RP_P, AHRS_YAW_P (1/s), INAV_TC_XY, INAV_TC_Z (s), GPS_DELAY_MS
# (0 = the receiver default, RECEIVER_LAG_MS), INS_GYR_CAL, COMPASS_USE, COMPASS_ENABLE.
PARAM_GROUP = group("AHRS_RP_P", "AHRS_YAW_P", "INAV_TC_", "GPS_DELAY_MS", "INS_GYR_CAL", "COMPASS_USE",
                    "COMPASS_ENABLE")
RECEIVER_LAG_MS = 100.0  # the simulated receiver's SIM_GPS_LAG_MS default


class Estimator:
    # CPython 3.11 keeps more than 30 instance attributes in a plain dict (slower loads and
    # stores); the attributes set in __init__ are slots. __dict__ stays for anything else.
    __slots__ = ("params", "home_lat_deg", "home_lon_deg", "home_alt_m", "q0", "q1", "q2", "q3", "roll",
                 "pitch", "yaw", "gyro_x", "gyro_y", "gyro_z", "pn", "pe", "pd", "vn", "ve", "vd", "alt_m",
                 "climb_m_s", "accel_ef_z", "healthy", "gps_ok", "_st", "_no_lpf", "__dict__")

    def __init__(self, params, home_lat_deg, home_lon_deg, home_alt_m):
        self.params = params
        self.home_lat_deg, self.home_lon_deg, self.home_alt_m = home_lat_deg, home_lon_deg, home_alt_m
        self._st = k.new_state(home_lat_deg, home_lon_deg)
        self.roll = self.pitch = self.yaw = 0.0
        self.q0, self.q1, self.q2, self.q3 = 1.0, 0.0, 0.0, 0.0
        self.gyro_x = self.gyro_y = self.gyro_z = 0.0
        self.pn = self.pe = self.pd = self.vn = self.ve = self.vd = 0.0
        self.alt_m = self.climb_m_s = self.accel_ef_z = 0.0
        self.healthy = self.gps_ok = False
        self._no_lpf = np.zeros(3)     # the filter state when no consumer passes one
        self._load_params()
        params.subscribe_group(PARAM_GROUP, self._load_params)

    def _load_params(self):
        p, st = self.params, self._st
        st[k.KP] = float(p.get("AHRS_RP_P"))
        st[k.KYAW] = float(p.get("AHRS_YAW_P"))
        tc, tz = max(float(p.get("INAV_TC_XY")), 0.1), max(float(p.get("INAV_TC_Z")), 0.1)
        # position error gains (AP_InertialNav), velocity error gains (ours), per axis n, e, d
        gains = ((k.K1, (3 / tc, 3 / tc, 3 / tz)), (k.K2, (3 / tc**2, 3 / tc**2, 3 / tz**2)),
                 (k.K3, (1 / tc**3, 1 / tc**3, 1 / tz**3)), (k.KV1, (2 / tc, 2 / tc, 1 / tz)),
                 (k.KV2, (1 / tc**2, 1 / tc**2, 0.5 / tz**2)))
        for i, g in gains:
            st[i:i + 3] = g
        st[k.LAG_US] = (float(p.get("GPS_DELAY_MS")) or RECEIVER_LAG_MS) * 1000.0
        st[k.GYR_CAL] = float(p.get("INS_GYR_CAL") >= 0.5)
        st[k.USE_MAG] = float(p.get("COMPASS_USE") >= 0.5 and p.get("COMPASS_ENABLE") >= 0.5)

    def calibrate_gyros(self):
        """Restart the boot gyro calibration (MAV_CMD_PREFLIGHT_CALIBRATION)."""
        st = self._st
        st[k.CAL_SUM:k.CAL_FIRST + 6] = [0.0] * (k.CAL_FIRST + 6 - k.CAL_SUM)
        st[k.T_S] = 0.0

    @property
    def state(self):
        """The kernel state (read it, do not write it): the last tick's outputs are at
        ``estimator_kernel.OUT_EULER``, ``OUT_GYRO``, ``OUT_ACC_D``, ``POS`` and ``VEL``."""
        return self._st

    # occasional readers: views of the state (Python floats)
    @property
    def bias_x(self):
        return float(self._st[k.BIAS])

    @property
    def bias_y(self):
        return float(self._st[k.BIAS + 1])

    @property
    def bias_z(self):
        return float(self._st[k.BIAS + 2])

    @property
    def lat_deg(self):
        return latlon_from_ne(self.home_lat_deg, self.home_lon_deg, self.pn, self.pe)[0]

    @property
    def lon_deg(self):
        return latlon_from_ne(self.home_lat_deg, self.home_lon_deg, self.pn, self.pe)[1]

    def update(self, frame, dt_s, lpf=None, lpf_alpha=0.0) -> float:
        """One tick from a SensorFrame. ``lpf`` (3 floats, filter factor ``lpf_alpha``): a
        consumer's low-pass filter of the new earth-frame acceleration (the land detector's),
        run in the same compiled call; returns its filtered length (0 without one)."""
        f = frame
        if f.gps_new:
            self._st[k.GPS_IN:k.GPS_IN + 8] = (1.0, f.gps_fix, f.gps_num_sats, f.gps_lat_deg, f.gps_lon_deg,
                                               f.gps_vn, f.gps_ve, f.gps_vd)
        (self.q0, self.q1, self.q2, self.q3, self.roll, self.pitch, self.yaw, self.gyro_x, self.gyro_y,
         self.gyro_z, self.pn, self.pe, self.pd, self.vn, self.ve, self.vd, self.alt_m, self.climb_m_s,
         self.accel_ef_z, self.healthy, self.gps_ok, lpf_len) = k.step_and_accel_lpf(
            self._st, self._no_lpf if lpf is None else lpf, lpf_alpha, dt_s, f.time_us, f.gyro_x, f.gyro_y,
            f.gyro_z, f.acc_x, f.acc_y, f.acc_z, f.mag_x, f.mag_y, f.mag_z, f.baro_new, f.baro_alt_m)
        return lpf_len
