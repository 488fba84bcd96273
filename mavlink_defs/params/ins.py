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
  + _xyz("INS_POS1", 0.0, -5.0, 5.0, "m", "IMU position from the centre of gravity, body FRD,")
