"""Sensor suite: truth from the plant -> what the flight controller's drivers deliver.

One ``SensorSuite.sample(time_us, plant)`` per 400 Hz tick fills one reused ``SensorFrame``
(plain float/bool attributes, SI units, body FRD / NED; see docs/ARCHITECTURE.md).

Rates: IMU every tick; compass 100 Hz; baro 50 Hz; battery monitor 10 Hz; GPS at SIM_GPS_HZ
with SIM_GPS_LAG_MS latency. Between samples a sensor's attributes hold their last value. The
IMU chain (imu_jit) and the baro, compass and battery monitor (sensors_jit) are one kernel call
a tick; the frame's slots are written from it only when a reading is new. The GPS is Python.

Randomness: one seed. Each sensor draws from its own ``random.Random`` stream derived from it
(``Random(seed * 1000003 + k)``); the global RNG and numpy are never used per tick. A white
N(0, 1) draw is ``_GAUSS[rng.getrandbits(16)]``: one of 65536 fixed normal deviates (rescaled to
mean 0, std 1 exactly), picked uniformly at random. It is ~5x faster than ``rng.gauss``; the
price is a discrete distribution with tails cut at 4.4 sigma, harmless for sensor noise. The IMU,
baro, compass and battery streams are drawn a second of samples at a time (``getrandbits(32 n)``
is the n words that n calls of ``getrandbits(16)`` take the top halves of: the same deviates in
the same order).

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
from quad_sitl.sim import imu_jit, sensors_jit as sj
from quad_sitl.sim.sensors_jit import EARTH_FIELD_G, POWER_MODULE_AMP_PER_V, POWER_MODULE_VOLT_DIV  # noqa: F401
from quad_sitl.sim.harmonic_notch import HarmonicNotch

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


def _deviates(getrandbits, n: int):
    """n N(0, 1) deviates of a stream, each ``_GAUSS[getrandbits(16)]`` as one draw at a time
    would take (a numpy array)."""
    words = np.frombuffer(getrandbits(32 * n).to_bytes(4 * n, "little"), dtype="<u4")
    return _GAUSS_ARRAY[words >> 16]
DEV_BLOCK_TICKS = sj.IMU_DEV_TICKS      # IMU deviates drawn a second of ticks at a time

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
        # the IMU chain's state and N(0, 1) deviates (6 a tick), the baro, compass and battery
        # monitor's state and deviate blocks (sensors_jit): with numba, views of one buffer
        self._buffer, self._imu, self._dev, self._slow, self._sdev = sj.new_arrays()
        self._dev_left = 0                               # ticks of them not yet used
        self.frame = SensorFrame()
        self.frame.imu_temp_c = IMU_TEMP_C  # constant: written once
        self._slow[sj.HOME_ALT] = self.home_alt_m
        for bit in (sj.REFILL_BARO, sj.REFILL_MAG, sj.REFILL_BATT):
            self._refill(bit)
        self._gps_due_us = 0    # the earliest time the GPS captures or delivers a fix
        self._gps_next = 0
        self._gps_pending = deque()
        self._gps_err = [0.0, 0.0, 0.0]
        self._gps_err_start = True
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
        sl = self._slow
        sl[sj.BARO_SIGMA], sl[sj.BARO_DRIFT] = g("SIM_BARO_RND"), g("SIM_BARO_DRIFT")
        self._gps_on = g("SIM_GPS_DISABLE") < 0.5
        hz = min(max(g("SIM_GPS_HZ"), 0.1), 50.0)
        self._gps_period_us = int(round(1e6 / hz))
        self._gps_lag_us = int(round(max(g("SIM_GPS_LAG_MS"), 0.0) * 1000.0))
        self._gps_noise = g("SIM_GPS_NOISE")
        self._gps_sats = int(g("SIM_GPS_NUMSATS"))
        sl[sj.MAG_SIGMA] = g("SIM_MAG_RND") * 1e-3  # mGauss -> gauss
        mon = (g("BATT_VOLT_MULT"), g("BATT_VLT_OFFSET"), g("BATT_AMP_PERVLT"), g("BATT_AMP_OFFSET"))
        sl[sj.BATT_CAL_ON] = 0.0 if mon == (POWER_MODULE_VOLT_DIV, 0.0, POWER_MODULE_AMP_PER_V, 0.0) else 1.0
        sl[sj.BATT_CAL:sj.BATT_CAL + 4] = mon
        sl[sj.MAG_ON] = 1.0 if g("COMPASS_ENABLE") >= 0.5 else 0.0
        cal = compass_correction(p)
        sl[sj.MAG_CAL_ON] = 0.0 if cal is None else 1.0
        if cal is not None:
            rot, ofs, scale, soft = cal
            sl[sj.MAG_ROT:sj.MAG_ROT + 9] = [float(x) for row in rot for x in row]
            sl[sj.MAG_OFS:sj.MAG_OFS + 3] = ofs
            sl[sj.MAG_SCALE] = scale
            sl[sj.MAG_SOFT:sj.MAG_SOFT + 9] = [x for row in soft for x in row]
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
            # the common case: the IMU chain and the slower sensors in one kernel call
            if self._buffer is not None:
                gx, gy, gz, ax, ay, az, done = sj.sample_buffer(self._buffer, plant.buffer, time_us)
            else:
                gx, gy, gz, ax, ay, az, done = sj.sample(self._imu, self._dev, self._slow, self._sdev, plant.truth,
                                                         plant.battery.state, time_us)
        else:
            gx, gy, gz, ax, ay, az = self._imu_step_by_step(time_us, plant)
            done = sj.slow(self._slow, self._sdev, plant.truth, plant.battery.state, time_us)
        f.time_us = time_us
        f.gyro_x, f.gyro_y, f.gyro_z = gx, gy, gz
        f.acc_x, f.acc_y, f.acc_z = ax, ay, az
        if f.baro_new:
            f.baro_new = False
        if f.gps_new:
            f.gps_new = False
        if done:
            self._publish_slow(done)
        if time_us >= self._gps_due_us:
            self._gps(time_us, plant.snap)
        return f

    def _imu_step_by_step(self, time_us, plant) -> tuple:
        """Noise, the IMU effects, vibration, then the INS filters (started at steady state)."""
        s = plant.snap
        gx, gy, gz, ax, ay, az = imu_jit.noise(self._imu, self._dev, plant.truth)
        fx = plant.imu_effects()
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
        return imu_jit.filters(self._imu, gx, gy, gz, ax, ay, az)

    def vibration_levels(self) -> tuple:
        """The accelerometer's vibration level per axis (m/s^2 RMS about its 5 Hz mean, 2 Hz
        filtered; the VIBE record's VibeX/Y/Z), over every sample since the start."""
        k, at = self._imu, imu_jit.VIBE_SQ
        return (math.sqrt(k[at]), math.sqrt(k[at + 1]), math.sqrt(k[at + 2]))

    def _draw_deviates(self) -> None:
        """The next DEV_BLOCK_TICKS ticks of IMU deviates: 3 from the gyro stream and 3 from the
        accel stream a tick."""
        dev = np.empty((DEV_BLOCK_TICKS, 6))
        for col, bits in ((0, self._gbits), (3, self._abits)):
            dev[:, col:col + 3] = _deviates(bits, 3 * DEV_BLOCK_TICKS).reshape(DEV_BLOCK_TICKS, 3)
        self._dev[:] = dev.ravel() if jit.available() else dev.ravel().tolist()
        self._imu[imu_jit.DEV_AT] = 0.0
        self._dev_left = DEV_BLOCK_TICKS

    def _refill(self, bits_used: int) -> None:
        """New deviate blocks for the slow sensors whose REFILL_ bit is set (sensors_jit)."""
        for bit, stream, at, start, n in ((sj.REFILL_BARO, "baro", sj.BARO_I, sj.BARO_DEV, sj.BARO_DEV_N),
                                          (sj.REFILL_MAG, "mag", sj.MAG_I, sj.MAG_DEV, sj.MAG_DEV_N),
                                          (sj.REFILL_BATT, "batt", sj.BATT_I, sj.BATT_DEV, sj.BATT_DEV_N)):
            if bits_used & bit:
                block = _deviates(self.rngs[stream].getrandbits, n)
                self._sdev[start:start + n] = block if jit.available() else block.tolist()
                self._slow[at] = 0.0

    def _publish_slow(self, done: int) -> None:
        """The readings the slow kernel just took into the frame; used-up deviate blocks refilled."""
        f, sl = self.frame, self._slow
        if done & sj.NEW_BARO:
            alt = float(sl[sj.BARO_ALT_AMSL])
            f.baro_alt_m = float(sl[sj.BARO_ALT])
            f.baro_press_pa = isa_pressure_pa(alt)
            f.baro_temp_c = 15.0 - 0.0065 * alt
            f.baro_new = True
        if done & sj.NEW_MAG:
            m = sj.MAG_OUT
            f.mag_x, f.mag_y, f.mag_z = float(sl[m]), float(sl[m + 1]), float(sl[m + 2])
        if done & sj.NEW_BATT:
            f.batt_voltage_v, f.batt_current_a = float(sl[sj.BATT_V]), float(sl[sj.BATT_A])
            f.batt_consumed_mah = float(sl[sj.BATT_MAH])
        if done >= sj.REFILL_BARO:
            self._refill(done)

    @property
    def mag_raw_g(self) -> tuple:
        """The last compass sample before the COMPASS_ corrections (gauss): what a calibration fits."""
        m = sj.MAG_RAW
        return (float(self._slow[m]), float(self._slow[m + 1]), float(self._slow[m + 2]))

    def _gps(self, time_us, s) -> None:
        """Capture a fix when due, deliver the oldest when its lag is over; then when next."""
        if time_us >= self._gps_next:
            self._gps_next = time_us - time_us % self._gps_period_us + self._gps_period_us
            self._capture_gps(time_us, s)
        pend = self._gps_pending
        if pend and time_us >= pend[0][0]:
            self._deliver_gps(pend)
        self._gps_due_us = min(self._gps_next, pend[0][0]) if pend else self._gps_next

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
        self._slow[sj.BARO_REF_SET] = 0.0

    # --- GPS ---------------------------------------------------------------------------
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

