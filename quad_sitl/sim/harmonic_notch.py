"""The gyro harmonic notch of AP_InertialSensor (INS_HNTCH_*), with its frequency tracking
(AP_Vehicle::update_dynamic_notch), as ArduCopter 4.5.7 runs it.

The filters themselves are kernels in imu_jit (``notch_update`` sets the coefficients, the IMU
kernel applies them to the calibrated gyro before the low-pass filter). This object reads the
parameters and decides the centre frequency:

- read at boot only (the Simulation is rebuilt on a reboot): INS_HNTCH_ENABLE, HMNCS, REF, OPTS
  (4.5.7 marks them RebootRequired; ENABLE allocates the filters at start-up);
- read again whenever a parameter changes (SensorSuite's reload): FREQ, BW, ATT (A and Q), MODE,
  FM_RAT;
- ``track(time_us, throttle_out, omega_rad_s)`` after each FC tick, at 200 Hz (OPTS bit 2: every
  tick): REF 0 or MODE 0 (fixed) or 2 (RPM sensor, none fitted) hold FREQ; MODE 1 (throttle)
  FREQ x max(FM_RAT, sqrt(throttle / REF)); MODE 3 (ESC telemetry: the simulated ESCs report the
  rotor speed) max(FREQ, mean motor Hz x REF), or with OPTS bit 1 one notch per motor at
  max(FREQ, motor Hz).
The notch's Q follows NotchFilter::calculate_A_and_Q (from FREQ and BW, kept for every
harmonic; double and triple notches split BW); A = 10^(-ATT/40), a gain of A^2 at the centre.
"""

from __future__ import annotations

import math

from quad_sitl.sim import imu_jit

UPDATE_PERIOD_MS = 5                       # AP_Vehicle::update_dynamic_notch_at_specified_rate
MODE_FIXED, MODE_THROTTLE, MODE_RPM, MODE_ESC = 0, 1, 2, 3
OPT_DOUBLE, OPT_MULTI_SOURCE, OPT_LOOP_RATE, OPT_TRIPLE = 1, 2, 4, 16
TWO_PI = 2.0 * math.pi


class HarmonicNotch:
    def __init__(self, params, k, sample_rate_hz: float):
        self.params = params
        self._k = k
        g = params.get
        self.enabled = int(g("INS_HNTCH_ENABLE")) != 0 and int(g("INS_HNTCH_HMNCS")) != 0
        opts = int(g("INS_HNTCH_OPTS"))
        self._ref = float(g("INS_HNTCH_REF"))
        self._loop_rate = bool(opts & OPT_LOOP_RATE)
        self._multi_source = bool(opts & OPT_MULTI_SOURCE)
        self._composite = 2 if opts & OPT_DOUBLE else 3 if opts & OPT_TRIPLE else 1
        self._last_ms = None
        k[imu_jit.NOTCH_N] = 0.0
        if not self.enabled:
            return
        k[imu_jit.NOTCH_FS] = float(sample_rate_hz)
        k[imu_jit.NOTCH_COMPOSITE] = float(self._composite)
        k[imu_jit.NOTCH_HARMONICS] = float(int(g("INS_HNTCH_HMNCS")))
        self.load()

    def load(self) -> None:
        """FREQ, BW, ATT: A, Q and the spread of a double/triple notch (HarmonicNotchFilter::init)."""
        g, k = self.params.get, self._k
        self._freq_hz = float(g("INS_HNTCH_FREQ"))
        self._mode = int(g("INS_HNTCH_MODE"))
        self._min_ratio = float(g("INS_HNTCH_FM_RAT"))
        bw = float(g("INS_HNTCH_BW"))
        centre = min(max(self._freq_hz, bw * 0.52), float(k[imu_jit.NOTCH_FS]) * 0.48)
        k[imu_jit.NOTCH_SPREAD] = bw / (32.0 * centre)
        bw_each = bw / self._composite
        k[imu_jit.NOTCH_A] = 10.0 ** (-float(g("INS_HNTCH_ATT")) / 40.0)
        octaves = math.log2(centre / (centre - bw_each / 2.0)) * 2.0
        k[imu_jit.NOTCH_Q] = math.sqrt(2.0 ** octaves) / (2.0 ** octaves - 1.0)
        self._last_ms = None               # new shape: recompute the filters at the next tick

    def centres_hz(self, throttle_out: float, omega_rad_s) -> list[float]:
        """The centre frequencies of the base harmonic, one or one per motor (update_dynamic_notch)."""
        f, ref, mode = self._freq_hz, self._ref, self._mode
        if ref == 0.0 or mode not in (MODE_THROTTLE, MODE_ESC):
            return [f]
        if mode == MODE_THROTTLE:
            return [f * max(self._min_ratio, math.sqrt(max(0.0, throttle_out) / ref))]
        motor_hz = [w / TWO_PI for w in omega_rad_s]
        if self._multi_source:
            return [max(f, m) for m in motor_hz[:4]]
        return [max(f, sum(motor_hz) / len(motor_hz) * ref)]

    def track(self, time_us: int, throttle_out: float, omega_rad_s) -> None:
        """Move the notch to the rotor frequency of now: every tick with OPTS bit 2, else when more
        than 5 ms (of millis()) went by since the last move, as AP_Vehicle decimates to "200 Hz"."""
        now_ms = time_us // 1000
        if not self._loop_rate and self._last_ms is not None and now_ms - self._last_ms <= UPDATE_PERIOD_MS:
            return
        self._last_ms = now_ms
        c = self.centres_hz(throttle_out, omega_rad_s) + [0.0, 0.0, 0.0]
        imu_jit.notch_update(self._k, c[0], c[1], c[2], c[3], min(len(c) - 3, 4))
