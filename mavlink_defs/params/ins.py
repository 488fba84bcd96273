"""Inertial sensor parameters (AP_InertialSensor). Offsets/scales are the calibration the FC applies."""

from mavlink_defs.params.param import Param as P

GROUP = "Inertial sensors (INS_)"


def _xyz(prefix: str, default: float, lo: float, hi: float, units: str, what: str) -> tuple:
    return tuple(P(f"{prefix}_{ax}", "FLOAT", default, lo, hi, units, f"{what} {ax}") for ax in "XYZ")


def _hn(suffix: str, typ: str, default: float, lo: float, hi: float, units: str, doc: str, reboot=False) -> P:
    """One INS_HNTCH_ row, shown only while INS_HNTCH_ENABLE is 1."""
    return P(f"INS_HNTCH_{suffix}", typ, default, lo, hi, units, "harmonic notch " + doc, reboot=reboot,
             enabled_by="INS_HNTCH_ENABLE")


PARAMS = (
    P("INS_GYRO_FILTER", "INT16", 20, 0, 256, "Hz", "gyro low-pass filter cutoff; 0 = off"),
    P("INS_ACCEL_FILTER", "INT16", 20, 0, 256, "Hz", "accelerometer low-pass filter cutoff; 0 = off"),
    P("INS_USE", "INT8", 1, 0, 1, "", "use the first IMU"),
    P("INS_GYR_CAL", "INT8", 1, 0, 1, "", "gyro calibration at boot: 0 = never, 1 = at start-up"),
) + _xyz("INS_GYROFFS", 0.0, -0.5, 0.5, "rad/s", "gyro offset") \
  + _xyz("INS_ACCOFFS", 0.001, -3.5, 3.5, "m/s/s",
         "accelerometer offset (SITL's calibration: 0.001, as copter.parm; all three exactly 0 = never "
         "calibrated, pre-arm '3D Accel calibration needed')") \
  + _xyz("INS_ACCSCAL", 1.001, 0.8, 1.2, "", "accelerometer scale (SITL's calibration: 1.001, as copter.parm)") \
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
    # the gyro harmonic notch (HarmonicNotchFilterParams; quad_sitl/sim/harmonic_notch.py): 4.5.7
    # publishes INS_HNTCH_ENABLE 0 and shows the rest once it is 1; the filter runs from the next boot
    P("INS_HNTCH_ENABLE", "INT8", 0, 0, 1, "", "harmonic notch filter on the gyros (runs from the next boot)",
      reboot=True),
    _hn("FREQ", "FLOAT", 80.0, 10.0, 495.0, "Hz",
        "base centre frequency: the static notch, the throttle notch at REF throttle, the lowest one otherwise"),
    _hn("BW", "FLOAT", 40.0, 5.0, 250.0, "Hz", "bandwidth at the base frequency (the Q is kept on the harmonics)"),
    _hn("ATT", "FLOAT", 40.0, 5.0, 50.0, "dB", "attenuation at the centre frequency"),
    _hn("HMNCS", "INT32", 3, 0, 65535, "", "harmonics bitmask: bit 0 the base frequency, bit 1 twice it, ...",
        reboot=True),
    _hn("REF", "FLOAT", 0.0, 0.0, 1.0, "",
        "0 = the notch stays at FREQ; throttle mode: the hover throttle at FREQ; ESC mode: scale of the "
        "motor frequency (1 = as measured)", reboot=True),
    _hn("MODE", "INT8", 1, 0, 3, "",
        "frequency tracking: 0 fixed, 1 throttle, 2 RPM sensor (none fitted: stays at FREQ), 3 ESC telemetry "
        "(the simulated ESCs' rotor speed)"),
    _hn("OPTS", "INT16", 0, 0, 31, "",
        "options bitmask: 1 double notch, 2 one notch per motor (ESC mode), 4 update at the loop rate "
        "(else 200 Hz), 8 all IMUs (there is one), 16 triple notch", reboot=True),
    _hn("FM_RAT", "FLOAT", 1.0, 0.1, 1.0, "", "throttle mode: lowest frequency as a fraction of FREQ"),
) + tuple(P(f"INS_LOG_BAT_{suffix}", "INT16" if typ else "INT8", default, lo, hi, units,
            f"IMU batch sampler {what} (no ISBH/ISBD batch logging: screen-only)", screen=True)
          for suffix, typ, default, lo, hi, units, what in (
              ("CNT", 1, 1024, 32, 8192, "", "samples per batch"),
              ("MASK", 0, 0, 0, 127, "", "sensors to sample (bitmask)"),
              ("OPT", 0, 0, 0, 15, "", "options bitmask"),
              ("LGIN", 0, 20, 1, 20, "ms", "logging interval"),
              ("LGCT", 0, 32, 1, 100, "", "samples logged per interval")))
