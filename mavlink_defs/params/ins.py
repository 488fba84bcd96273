"""Inertial sensor parameters (AP_InertialSensor). Offsets/scales are the calibration the FC applies."""

from mavlink_defs.params.param import Param as P

GROUP = "Inertial sensors (INS_)"


def _xyz(prefix: str, default: float, lo: float, hi: float, units: str, what: str) -> tuple:
    return tuple(P(f"{prefix}_{ax}", "FLOAT", default, lo, hi, units, f"{what} {ax}") for ax in "XYZ")


PARAMS = (
    P("INS_GYRO_FILTER", "INT16", 20, 0, 256, "Hz", "gyro low-pass filter cutoff; 0 = off"),
    P("INS_ACCEL_FILTER", "INT16", 20, 0, 256, "Hz", "accelerometer low-pass filter cutoff; 0 = off"),
    P("INS_USE", "INT8", 1, 0, 1, "", "use the first IMU"),
    P("INS_GYR_CAL", "INT8", 1, 0, 1, "", "gyro calibration at boot: 0 = never, 1 = at start-up"),
) + _xyz("INS_GYROFFS", 0.0, -0.5, 0.5, "rad/s", "gyro offset") \
  + _xyz("INS_ACCOFFS", 0.0, -3.5, 3.5, "m/s/s", "accelerometer offset") \
  + _xyz("INS_ACCSCAL", 1.0, 0.8, 1.2, "", "accelerometer scale") \
  + _xyz("INS_POS1", 0.0, -5.0, 5.0, "m", "IMU position from the centre of gravity, body FRD,") + (
    P("INS_GYR_ID", "INT32", 2752772, 0, 2147483647, "",
      "device id of the gyro (SITL's simulated IMU; a GCS shows the IMU as present)", screen=True),
    P("INS_ACC_ID", "INT32", 2753028, 0, 2147483647, "", "device id of the accelerometer (as INS_GYR_ID)", screen=True),
    P("INS_FAST_SAMPLE", "INT8", 1, 0, 7, "", "fast-sampling IMU mask (the simulated IMU samples at the loop rate)",
      screen=True),
    P("INS_STILL_THRESH", "FLOAT", 2.5, 0.05, 50.0, "",
      "how still the vehicle must be for a gyro/accel calibration (the simulated vehicle sits still)", screen=True),
    P("INS_TRIM_OPTION", "INT8", 1, 0, 2, "", "accel calibration also sets AHRS_TRIM: 1 = from the level position", screen=True),
    P("INS_ACC_BODYFIX", "INT8", 2, 1, 2, "", "accel calibration body-fixed (1) or vehicle-fixed (2)", screen=True),
    P("INS_GYRO_RATE", "INT8", 0, 0, 3, "", "gyro backend rate multiplier (the simulated IMU runs at the loop rate)",
      screen=True),
    # 4.5.7 publishes INS_HNTCH_ENABLE 0 and shows the other INS_HNTCH_* only once it is 1
    P("INS_HNTCH_ENABLE", "INT8", 0, 0, 0, "",
      "harmonic notch filter on the gyros: not emulated, so only 0 (off) is accepted", screen=True),
) + tuple(P(f"INS_LOG_BAT_{suffix}", "INT16" if typ else "INT8", default, lo, hi, units,
            f"IMU batch sampler {what} (no ISBH/ISBD batch logging: screen-only)", screen=True)
          for suffix, typ, default, lo, hi, units, what in (
              ("CNT", 1, 1024, 32, 8192, "", "samples per batch"),
              ("MASK", 0, 0, 0, 127, "", "sensors to sample (bitmask)"),
              ("OPT", 0, 0, 0, 15, "", "options bitmask"),
              ("LGIN", 0, 20, 1, 20, "ms", "logging interval"),
              ("LGCT", 0, 32, 1, 100, "", "samples logged per interval")))
