"""Sensor suite: truth from the plant -> what the flight controller's drivers deliver.

One ``SensorSuite.sample(time_us, plant)`` per 400 Hz tick fills one reused ``SensorFrame``
(plain float/bool attributes, SI units, body FRD / NED; see docs/ARCHITECTURE.md).

Rates: IMU every tick; compass 100 Hz; baro 50 Hz; battery monitor 10 Hz; GPS at SIM_GPS_HZ
with SIM_GPS_LAG_MS latency. Between samples a sensor's attributes hold their last value.

Randomness: one seed. Each sensor draws from its own ``random.Random`` stream derived from it
(``Random(seed * 1000003 + k)``); the global RNG and numpy are never used per tick. A white
N(0, 1) draw is ``_GAUSS[rng.getrandbits(16)]``: one of 65536 fixed normal deviates (rescaled to
mean 0, std 1 exactly), picked uniformly at random. It is ~5x faster than ``rng.gauss``; the
price is a discrete distribution with tails cut at 4.4 sigma, harmless for sensor noise. The IMU
draws them a second of ticks at a time (``getrandbits(32 n)`` is the n words that n calls of
``getrandbits(16)`` take the top halves of: the same deviates in the same order).

The INS low-pass filters (INS_GYRO_FILTER, INS_ACCEL_FILTER, 2-pole Butterworth as
ArduPilot's LowPassFilter2p, 0 = off) are applied here, so the frame's IMU values are what
AP_InertialSensor hands to the rest of the firmware.
"""

from __future__ import annotations

import math
import random
from collections import deque
from datetime import datetime, timezone

import numpy as np

from mavlink_defs.params import BY_NAME, group
from quad_sitl import jit
from quad_sitl.geo import latlon_from_ne, ne_from_latlon
from quad_sitl.sim import imu_jit
from quad_sitl.sim.harmonic_notch import HarmonicNotch

# Earth magnetic field at the home area (Madrid/Leganes, ~40.3 N 3.8 W, 2026), gauss, NED.
# Estimate from WMM-2025-like values: total ~0.450 G, inclination ~55 deg, declination ~+0.4 deg.
EARTH_FIELD_G = (0.258, 0.0018, 0.368)

# GPS time of the sim's t = 0: 2026-01-01 00:00:00 UTC (GPS = UTC + 18 leap seconds).
_GPS_EPOCH = datetime(1980, 1, 6, tzinfo=timezone.utc)
_START_UTC = datetime(2026, 1, 1, tzinfo=timezone.utc)
GPS_START_MS = int(round(((_START_UTC - _GPS_EPOCH).total_seconds() + 18.0) * 1000.0))
_WEEK_MS = 604800000

# Parameters read (units as mavlink_defs/params): SIM_ACC1_RND m/s^2 and SIM_GYR1_RND deg/s
# (1-sigma white noise), SIM_ACC1_BIAS_* m/s^2, SIM_GYR1_BIAS_* rad/s, SIM_BARO_RND m,
# SIM_BARO_DRIFT m/s, SIM_GPS_DISABLE, SIM_GPS_HZ, SIM_GPS_LAG_MS, SIM_GPS_NOISE m (1-sigma of
# a slow Gauss-Markov wander, see GPS_NOISE_TAU_S), SIM_GPS_NUMSATS, SIM_GPS_GLITCH_X/Y deg and
# _Z m, SIM_MAG_RND mGauss, SIM_VIB_FREQ_X/Y/Z Hz, SIM_VIB_MOT_MAX Hz, SIM_VIB_MOT_MULT,
# INS_GYRO_FILTER / INS_ACCEL_FILTER Hz; the calibration the firmware applies to the raw
# readings: INS_GYROFFS_*, INS_ACCOFFS_*, INS_ACCSCAL_*, COMPASS_ENABLE, COMPASS_OFS_* (mGauss),
# COMPASS_SCALE, COMPASS_DIA_*/ODI_*, COMPASS_ORIENT with COMPASS_EXTERNAL, and the analog battery
# monitor's BATT_VOLT_MULT, BATT_VLT_OFFSET, BATT_AMP_PERVLT, BATT_AMP_OFFSET. ``params`` is a ParamStore:
# they are read again when one of PARAM_GROUP changes (ParamStore.subscribe_group), not per tick.
PARAM_GROUP = group("SIM_GYR1_", "SIM_ACC1_", "SIM_BARO_RND", "SIM_BARO_DRIFT", "SIM_GPS_", "SIM_MAG_RND",
                    "SIM_VIB_", "INS_GYRO_FILTER", "INS_ACCEL_FILTER", "INS_GYROFFS_", "INS_ACCOFFS_",
                    "INS_ACCSCAL_", "INS_HNTCH_", "COMPASS_", "BATT_VOLT_MULT", "BATT_VLT_OFFSET", "BATT_AMP_")

GPS_NOISE_TAU_S = 20.0  # correlation time of the GPS position error (Gauss-Markov)
GPS_VEL_NOISE_PER_M = 0.1  # GPS velocity noise sigma (m/s) per metre of SIM_GPS_NOISE
GPS_VERT_NOISE_FACTOR = 1.5  # vertical GPS error is larger than horizontal
GPS_HDOP = 0.7
IMU_TEMP_C = 35.0
IMU_RATE_HZ = 400.0
BATT_V_NOISE, BATT_I_NOISE = 0.01, 0.05  # V, A (1-sigma)
# The simulated power module's sense pins, as ArduPilot SITL's: V / 10.1 and I / 17 (A/V), so
# ArduCopter's BATT_VOLT_MULT / BATT_AMP_PERVLT defaults read true values (AP_BattMonitor_Analog)
POWER_MODULE_VOLT_DIV, POWER_MODULE_AMP_PER_V = 10.1, 17.0
BARO_PERIOD_US, MAG_PERIOD_US, BATT_PERIOD_US = 20000, 10000, 100000
# The simulated accelerometer's raw error is exactly what SITL's published calibration removes
# (the INS_ACCOFFS / INS_ACCSCAL defaults, copter.parm's 0.001 m/s^2 and 1.001): the default
# vehicle reads the truth, and one whose calibration is cleared (offsets 0, scales 1, which
# ArduCopter refuses to arm) reads 0.1 % + 1 mm/s^2 off, as an uncalibrated sensor would.
ACC_RAW_OFS_M_S2 = tuple(BY_NAME[f"INS_ACCOFFS_{ax}"].default for ax in "XYZ")
ACC_RAW_SCALE = tuple(BY_NAME[f"INS_ACCSCAL_{ax}"].default for ax in "XYZ")


def _make_gauss_table(n_bits=16):
    rng = random.Random(0x5EED5)
    n = 1 << n_bits
    t = [rng.gauss(0.0, 1.0) for _ in range(n)]
    mean = math.fsum(t) / n
    std = math.sqrt(math.fsum((x - mean) ** 2 for x in t) / n)
    return [(x - mean) / std for x in t]


_GAUSS = _make_gauss_table()
_GAUSS_ARRAY = np.array(_GAUSS)
DEV_BLOCK_TICKS = 400      # IMU deviates drawn a second of ticks at a time

FIELDS = (
    "time_us",
    "gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z", "imu_temp_c",
    "baro_alt_m", "baro_press_pa", "baro_temp_c", "baro_new",
    "gps_new", "gps_fix", "gps_lat_deg", "gps_lon_deg", "gps_alt_m", "gps_vn", "gps_ve", "gps_vd",
    "gps_num_sats", "gps_hdop", "gps_week", "gps_week_ms",
    "mag_x", "mag_y", "mag_z",
    "batt_voltage_v", "batt_current_a", "batt_consumed_mah",
)


class SensorFrame:
    """What the sensors deliver this tick. Plain attributes; see docs/ARCHITECTURE.md."""

    __slots__ = FIELDS

    def __init__(self):
        for name in FIELDS:
            setattr(self, name, 0.0)
        self.time_us = 0
        self.baro_new = self.gps_new = False
        self.gps_fix = self.gps_num_sats = self.gps_week = self.gps_week_ms = 0

    def as_dict(self):
        return {n: getattr(self, n) for n in FIELDS}

    def copy(self):
        c = SensorFrame.__new__(SensorFrame)
        for n in FIELDS:
            setattr(c, n, getattr(self, n))
        return c

    def __repr__(self):
        return "SensorFrame(" + ", ".join(f"{n}={getattr(self, n)!r}" for n in FIELDS) + ")"


def isa_pressure_pa(alt_m):
    """ISA troposphere pressure at a geopotential altitude (m AMSL)."""
    return 101325.0 * (1.0 - 2.25577e-5 * alt_m) ** 5.25588


def rotation_rows(code: int):
    """ArduPilot's Rotation enum 0..15 as a matrix (rows): yaw 45 deg x (code % 8), after a roll
    of 180 deg for 8..15 (ROTATION_ROLL_180_YAW_45 ... rotate the vector by Rz(yaw) Rx(180))."""
    yaw = math.radians(45.0 * (code % 8))
    c, s = math.cos(yaw), math.sin(yaw)
    if code % 2 == 0:                 # exact for the multiples of 90 deg
        c, s = round(c), round(s)
    f = -1.0 if code >= 8 else 1.0    # Rx(180): y -> -y, z -> -z
    return ((c, -s * f, 0.0), (s, c * f, 0.0), (0.0, 0.0, f))


def compass_correction(p):
    """(rotation rows, offsets G, scale, soft-iron rows) of AP_Compass's rotate_field and
    correct_field from the COMPASS_ parameters, or None when they change nothing."""
    g = lambda n: float(p.get(n))  # noqa: E731
    orient = int(g("COMPASS_ORIENT")) if int(g("COMPASS_EXTERNAL")) else 0
    ofs = tuple(g(f"COMPASS_OFS_{a}") * 1e-3 for a in "XYZ")
    scale = g("COMPASS_SCALE") or 1.0
    (dx, dy, dz), (oxy, oxz, oyz) = ((g(f"COMPASS_DIA_{a}") for a in "XYZ"), (g(f"COMPASS_ODI_{a}") for a in "XYZ"))
    soft = ((dx, oxy, oxz), (oxy, dy, oyz), (oxz, oyz, dz))
    if orient == 0 and ofs == (0.0, 0.0, 0.0) and scale == 1.0 and soft == ((1, 0, 0), (0, 1, 0), (0, 0, 1)):
        return None
    return rotation_rows(orient), ofs, scale, soft


def _mul(rows, v):
    return tuple(r[0] * v[0] + r[1] * v[1] + r[2] * v[2] for r in rows)


def _lpf2p_coeffs(fs, fc):
    """ArduPilot LowPassFilter2p (Butterworth, bilinear): (b0, b1, b2, a1, a2) or None = off."""
    if fc <= 0.0 or fc >= 0.5 * fs:
        return None
    ohm = math.tan(math.pi * fc / fs)
    c = 1.0 + 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm
    b0 = ohm * ohm / c
    return (b0, 2.0 * b0, b0, 2.0 * (ohm * ohm - 1.0) / c,
            (1.0 - 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm) / c)


class SensorSuite:
    def __init__(self, vehicle, params, seed: int):
        self.vehicle = vehicle
        self.params = params
        self.seed = int(seed)
        self.home_lat_deg = vehicle.home_lat_deg
        self.home_lon_deg = vehicle.home_lon_deg
        self.home_alt_m = vehicle.home_alt_m
        streams = [random.Random(self.seed * 1000003 + k) for k in range(7)]
        self.rngs = dict(zip(("gyro", "accel", "baro", "gps", "mag", "batt", "gps_walk"), streams))
        self._gbits = streams[0].getrandbits
        self._abits = streams[1].getrandbits
        self._dev = jit.new_state(6 * DEV_BLOCK_TICKS)   # the IMU's N(0, 1) deviates, 6 a tick
        self._dev_left = 0                               # ticks of them not yet used
        self.frame = SensorFrame()
        self.frame.imu_temp_c = IMU_TEMP_C  # constant: written once
        self._next_slow_us = 0  # the earliest time any slower sensor is due
        self._baro_next = self._mag_next = self._batt_next = 0
        self._baro_ref = None
        self._gps_next = 0
        self._gps_pending = deque()
        self._gps_err = [0.0, 0.0, 0.0]
        self._gps_err_start = True
        self.mag_raw_g = (0.0, 0.0, 0.0)
        self._batt_last_us = None
        self._imu = imu_jit.new_state()  # IMU noise constants, INS filter coefficients and state
        self.notch = HarmonicNotch(params, self._imu, IMU_RATE_HZ)   # configured at boot (reboot to change)
        self._filt_init = False
        self._vib_t = None
        self._vib_phase = [streams[1].uniform(0.0, 2.0 * math.pi) for _ in range(4)]
        self._load_params()
        params.subscribe_group(PARAM_GROUP, self._load_params)

    # --- parameters ------------------------------------------------------------
    def _load_params(self):
        p = self.params
        g = lambda n: float(p.get(n))  # noqa: E731
        self._sg = math.radians(g("SIM_GYR1_RND"))
        self._sa = g("SIM_ACC1_RND")
        self._gb = (g("SIM_GYR1_BIAS_X"), g("SIM_GYR1_BIAS_Y"), g("SIM_GYR1_BIAS_Z"))
        self._ab = (g("SIM_ACC1_BIAS_X"), g("SIM_ACC1_BIAS_Y"), g("SIM_ACC1_BIAS_Z"))
        self._sb = g("SIM_BARO_RND")
        self._baro_drift = g("SIM_BARO_DRIFT")
        self._gps_on = g("SIM_GPS_DISABLE") < 0.5
        hz = min(max(g("SIM_GPS_HZ"), 0.1), 50.0)
        self._gps_period_us = int(round(1e6 / hz))
        self._gps_lag_us = int(round(max(g("SIM_GPS_LAG_MS"), 0.0) * 1000.0))
        self._gps_noise = g("SIM_GPS_NOISE")
        self._gps_sats = int(g("SIM_GPS_NUMSATS"))
        self._sm = g("SIM_MAG_RND") * 1e-3  # mGauss -> gauss
        mon = (g("BATT_VOLT_MULT"), g("BATT_VLT_OFFSET"), g("BATT_AMP_PERVLT"), g("BATT_AMP_OFFSET"))
        self._batt_cal = None if mon == (POWER_MODULE_VOLT_DIV, 0.0, POWER_MODULE_AMP_PER_V, 0.0) else mon
        self._mag_on = g("COMPASS_ENABLE") >= 0.5
        self._mag_cal = compass_correction(p)
        lat0, lon0 = self.home_lat_deg, self.home_lon_deg      # the glitch (deg, deg, m) in m north, east, up
        self._glitch = (*ne_from_latlon(lat0, lon0, lat0 + g("SIM_GPS_GLITCH_X"), lon0 + g("SIM_GPS_GLITCH_Y")),
                        g("SIM_GPS_GLITCH_Z"))
        self._vib_freq = (g("SIM_VIB_FREQ_X"), g("SIM_VIB_FREQ_Y"), g("SIM_VIB_FREQ_Z"))
        self._vib_mot = g("SIM_VIB_MOT_MAX")
        self._vib_mult = g("SIM_VIB_MOT_MULT")
        self._vib = any(self._vib_freq) or self._vib_mot > 0.0
        self._gflt = _lpf2p_coeffs(IMU_RATE_HZ, g("INS_GYRO_FILTER"))
        self._aflt = _lpf2p_coeffs(IMU_RATE_HZ, g("INS_ACCEL_FILTER"))
        k = self._imu
        k[imu_jit.ACC_RAW_OFS:imu_jit.ACC_RAW_OFS + 3] = ACC_RAW_OFS_M_S2
        k[imu_jit.ACC_RAW_SCALE:imu_jit.ACC_RAW_SCALE + 3] = ACC_RAW_SCALE
        k[imu_jit.GYRO_BIAS:imu_jit.GYRO_BIAS + 3] = self._gb
        k[imu_jit.ACC_BIAS:imu_jit.ACC_BIAS + 3] = self._ab
        k[imu_jit.GYRO_SIGMA], k[imu_jit.ACC_SIGMA] = self._sg, self._sa
        for at, prefix in ((imu_jit.GYRO_OFS, "INS_GYROFFS"), (imu_jit.ACC_OFS, "INS_ACCOFFS"),
                           (imu_jit.ACC_SCALE, "INS_ACCSCAL")):
            k[at:at + 3] = [g(f"{prefix}_{ax}") for ax in "XYZ"]
        for on, coef, c in ((imu_jit.GYRO_ON, imu_jit.GYRO_COEF, self._gflt),
                            (imu_jit.ACC_ON, imu_jit.ACC_COEF, self._aflt)):
            if c is not None and k[on] == 0.0:
                self._filt_init = False     # a filter switched on starts at steady state
            k[on] = 0.0 if c is None else 1.0
            if c is not None:
                k[coef:coef + 5] = c        # a new cutoff keeps the state (AP's set_cutoff_frequency)
        if self.notch.enabled:
            self.notch.load()

    # --- one tick ----------------------------------------------------------------
    def sample(self, time_us: int, plant) -> SensorFrame:
        f = self.frame
        if not self._dev_left:
            self._draw_deviates()
        self._dev_left -= 1
        fx = plant.imu_effects()
        if not fx and not self._vib and self._filt_init:
            # the common case: truth -> noise -> INS filters in one kernel call
            gx, gy, gz, ax, ay, az = imu_jit.sample(self._imu, self._dev, plant.truth)
        else:
            s = plant.snap
            gx, gy, gz, ax, ay, az = imu_jit.noise(self._imu, self._dev, plant.truth)
            if fx:
                acc = [ax, ay, az]
                gyr = [gx, gy, gz]
                for e in fx:
                    e.imu(s, acc, gyr)
                ax, ay, az = acc
                gx, gy, gz = gyr
            if self._vib:
                dax, day, daz, dg = self._vibration(time_us, s)
                ax, ay, az = ax + dax, ay + day, az + daz
                gx, gy, gz = gx + dg, gy + dg, gz + dg
            if not self._filt_init:
                self._init_filters(gx, gy, gz, ax, ay, az)
            gx, gy, gz, ax, ay, az = imu_jit.filters(self._imu, gx, gy, gz, ax, ay, az)
        f.time_us = time_us
        f.gyro_x, f.gyro_y, f.gyro_z = gx, gy, gz
        f.acc_x, f.acc_y, f.acc_z = ax, ay, az

        if f.baro_new:
            f.baro_new = False
        if f.gps_new:
            f.gps_new = False
        if time_us >= self._next_slow_us:
            self._slow_sensors(time_us, plant.snap, plant)
        return f

    def vibration_levels(self) -> tuple:
        """The accelerometer's vibration level per axis (m/s^2 RMS about its 5 Hz mean, 2 Hz
        filtered; the VIBE record's VibeX/Y/Z), over every sample since the start."""
        k, at = self._imu, imu_jit.VIBE_SQ
        return (math.sqrt(k[at]), math.sqrt(k[at + 1]), math.sqrt(k[at + 2]))

    def _draw_deviates(self) -> None:
        """The next DEV_BLOCK_TICKS ticks of IMU deviates: 3 from the gyro stream and 3 from the
        accel stream a tick, each ``_GAUSS[getrandbits(16)]`` as one draw at a time would take."""
        n = 3 * DEV_BLOCK_TICKS
        dev = np.empty((DEV_BLOCK_TICKS, 6))
        for col, bits in ((0, self._gbits), (3, self._abits)):
            words = np.frombuffer(bits(32 * n).to_bytes(4 * n, "little"), dtype="<u4")
            dev[:, col:col + 3] = _GAUSS_ARRAY[words >> 16].reshape(DEV_BLOCK_TICKS, 3)
        self._dev[:] = dev.ravel() if jit.available() else dev.ravel().tolist()
        self._imu[imu_jit.DEV_AT] = 0.0
        self._dev_left = DEV_BLOCK_TICKS

    def _slow_sensors(self, time_us, s, plant):
        """Baro, compass, battery monitor and GPS, each when due; then when the next one is."""
        if time_us >= self._baro_next:
            self._baro_next = time_us - time_us % BARO_PERIOD_US + BARO_PERIOD_US
            self._sample_baro(time_us, s)
        if time_us >= self._mag_next:
            self._mag_next = time_us - time_us % MAG_PERIOD_US + MAG_PERIOD_US
            self._sample_mag(s)
        if time_us >= self._batt_next:
            self._batt_next = time_us - time_us % BATT_PERIOD_US + BATT_PERIOD_US
            self._sample_batt(time_us, plant.battery)
        if time_us >= self._gps_next:
            self._gps_next = time_us - time_us % self._gps_period_us + self._gps_period_us
            self._capture_gps(time_us, s)
        pend = self._gps_pending
        if pend and time_us >= pend[0][0]:
            self._deliver_gps(pend)
        nxt = min(self._baro_next, self._mag_next, self._batt_next, self._gps_next)
        self._next_slow_us = min(nxt, pend[0][0]) if pend else nxt

    def _vibration(self, time_us, s):
        """ArduPilot SITL's SIM_VIB_FREQ (fixed sine per accel axis, amplitude SIM_ACC1_RND) and
        SIM_VIB_MOT_MAX (a sine per motor at VIB_MOT_MAX * omega/omega_max, on every accel axis
        and gyro axis, amplitude SIM_ACC1_RND / SIM_GYR1_RND times SIM_VIB_MOT_MULT)."""
        t = time_us * 1e-6
        sin, two_pi = math.sin, 2.0 * math.pi
        fx, fy, fz = self._vib_freq
        a = self._sa
        dax = a * sin(two_pi * fx * t) if fx else 0.0
        day = a * sin(two_pi * fy * t) if fy else 0.0
        daz = a * sin(two_pi * fz * t) if fz else 0.0
        dg = 0.0
        if self._vib_mot > 0.0:
            last = self._vib_t
            dt = t - last if last is not None and t > last else 0.0
            self._vib_t = t
            k = two_pi * self._vib_mot / self.vehicle.omega_max_rad_s * dt
            m = 0.0
            ph = self._vib_phase
            for i, w in enumerate(s.omega_rad_s):
                ph[i] = (ph[i] + k * w) % two_pi
                m += sin(ph[i])
            m *= self._vib_mult
            dax, day, daz, dg = dax + a * m, day + a * m, daz + a * m, self._sg * m
        return dax, day, daz, dg

    def _init_filters(self, gx, gy, gz, ax, ay, az):
        """Start the filters at steady state on the first (calibrated) sample (LowPassFilter2p.reset)."""
        gx, gy, gz, ax, ay, az = imu_jit.correct(self._imu, gx, gy, gz, ax, ay, az)
        for c, at, vals in ((self._gflt, imu_jit.GYRO_STATE, (gx, gy, gz)),
                            (self._aflt, imu_jit.ACC_STATE, (ax, ay, az))):
            if c is not None:
                d = [v / (c[0] + c[1] + c[2]) for v in vals]
                self._imu[at:at + 6] = [d[0], d[0], d[1], d[1], d[2], d[2]]
        self._filt_init = True

    def recalibrate_baro(self) -> None:
        """MAV_CMD_PREFLIGHT_CALIBRATION baro: the next sample is the new ground reference."""
        self._baro_ref = None

    # --- slower sensors ---------------------------------------------------------------
    def _sample_baro(self, time_us, s):
        rng = self.rngs["baro"]
        alt = self.home_alt_m - s.pd + self._sb * _GAUSS[rng.getrandbits(16)] + self._baro_drift * time_us * 1e-6
        if self._baro_ref is None:
            self._baro_ref = alt
        f = self.frame
        f.baro_alt_m = alt - self._baro_ref
        f.baro_press_pa = isa_pressure_pa(alt)
        f.baro_temp_c = 15.0 - 0.0065 * alt
        f.baro_new = True

    def _sample_mag(self, s):
        mn, me, md = EARTH_FIELD_G
        bits = self.rngs["mag"].getrandbits
        sm = self._sm
        f = self.frame
        raw = (s.r11 * mn + s.r21 * me + s.r31 * md + sm * _GAUSS[bits(16)],
               s.r12 * mn + s.r22 * me + s.r32 * md + sm * _GAUSS[bits(16)],
               s.r13 * mn + s.r23 * me + s.r33 * md + sm * _GAUSS[bits(16)])
        self.mag_raw_g = raw           # what a compass calibration fits (before COMPASS_ corrections)
        cal = self._mag_cal
        if not self._mag_on:
            raw = (0.0, 0.0, 0.0)
        elif cal is not None:          # rotate_field, then correct_field: + offsets, x scale, soft iron
            rot, ofs, scale, soft = cal
            m = _mul(rot, raw)
            raw = _mul(soft, tuple((m[i] + ofs[i]) * scale for i in range(3)))
        f.mag_x, f.mag_y, f.mag_z = raw

    def _sample_batt(self, time_us, battery):
        bits = self.rngs["batt"].getrandbits
        f = self.frame
        if self._batt_last_us is not None:
            f.batt_consumed_mah += f.batt_current_a * (time_us - self._batt_last_us) / 3.6e6
        self._batt_last_us = time_us
        v = battery.voltage_v + BATT_V_NOISE * _GAUSS[bits(16)]
        i = battery.current_a + BATT_I_NOISE * _GAUSS[bits(16)]
        cal = self._batt_cal
        if cal is not None:            # the analog monitor: (pin - offset) x multiplier
            v_mult, v_ofs, a_per_v, a_ofs = cal
            v = (v / POWER_MODULE_VOLT_DIV - v_ofs) * v_mult
            i = (i / POWER_MODULE_AMP_PER_V - a_ofs) * a_per_v
        f.batt_voltage_v, f.batt_current_a = v, i

    def _capture_gps(self, time_us, s):
        """Truth (plus the receiver's error) at the measurement time; delivered lag later."""
        if not self._gps_on:
            self._gps_pending.clear()
            f = self.frame
            f.gps_fix = f.gps_num_sats = 0
            return
        n = self._gps_noise
        err = self._gps_err
        if n > 0.0:
            if self._gps_err_start:  # start the wander from its stationary distribution
                a, w = 0.0, 1.0
                self._gps_err_start = False
            else:
                a = math.exp(-self._gps_period_us * 1e-6 / GPS_NOISE_TAU_S)
                w = math.sqrt(1.0 - a * a)
            bits = self.rngs["gps_walk"].getrandbits
            for i, k in enumerate((n, n, n * GPS_VERT_NOISE_FACTOR)):
                err[i] = a * err[i] + w * k * _GAUSS[bits(16)]
        else:
            err[0] = err[1] = err[2] = 0.0
        sv = GPS_VEL_NOISE_PER_M * n
        bits = self.rngs["gps"].getrandbits
        gn, ge, gz = self._glitch
        self._gps_pending.append((
            time_us + self._gps_lag_us, time_us,
            s.pn + err[0] + gn, s.pe + err[1] + ge, s.pd + err[2] - gz,
            s.vn + sv * _GAUSS[bits(16)], s.ve + sv * _GAUSS[bits(16)], s.vd + sv * _GAUSS[bits(16)],
        ))

    def _deliver_gps(self, pend):
        _, t_meas, pn, pe, pd, vn, ve, vd = pend.popleft()
        f = self.frame
        f.gps_new = True
        f.gps_fix = 3
        f.gps_lat_deg, f.gps_lon_deg = latlon_from_ne(self.home_lat_deg, self.home_lon_deg, pn, pe)
        f.gps_alt_m = self.home_alt_m - pd
        f.gps_vn, f.gps_ve, f.gps_vd = vn, ve, vd
        f.gps_num_sats = self._gps_sats
        f.gps_hdop = GPS_HDOP
        ms = GPS_START_MS + t_meas // 1000
        f.gps_week, f.gps_week_ms = ms // _WEEK_MS, ms % _WEEK_MS

