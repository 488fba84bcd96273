"""Compass parameters (AP_Compass, first compass). The calibration (offsets, soft-iron matrix,
scale, orientation) is applied to the simulated compass reading (sim/sensors.py), so a wrong
value shows in the heading as it would on a vehicle; the compass calibration writes them."""

from mavlink_defs.params.param import Param as P

GROUP = "Compass (COMPASS_)"


def _xyz(prefix: str, default: float, lo: float, hi: float, units: str, what: str, screen=False) -> tuple:
    return tuple(P(f"{prefix}_{ax}", "FLOAT", default, lo, hi, units, f"{what} {ax}", screen=screen) for ax in "XYZ")


PARAMS = _xyz("COMPASS_OFS", 0.0, -3000.0, 3000.0, "mGauss", "hard-iron offset added to the raw field,") + (
    P("COMPASS_DEC", "FLOAT", 0.0, -3.142, 3.142, "rad",
      "declination (the estimator takes the simulated field's own direction)", screen=True),
    P("COMPASS_LEARN", "INT8", 0, 0, 3, "", "in-flight offset learning: 0 = off (only 0 is emulated)", screen=True),
    P("COMPASS_USE", "INT8", 1, 0, 1, "", "use the (first) compass for yaw"),
    P("COMPASS_AUTODEC", "INT8", 1, 0, 1, "", "declination from the position (see COMPASS_DEC)", screen=True),
    P("COMPASS_MOTCT", "INT8", 0, 0, 2, "", "motor interference compensation type (no interference is simulated)",
      screen=True),
) + _xyz("COMPASS_MOT", 0.0, -1000.0, 1000.0, "mGauss/A", "motor interference compensation", screen=True) + (
    P("COMPASS_ORIENT", "INT8", 0, 0, 15, "",
      "orientation of an external compass: 0 = none, 1..7 = yaw 45..315 deg, 8 = roll 180, 9..15 = roll 180 "
      "and yaw 45..315 (ArduPilot's Rotation enum; higher values are not emulated)"),
    P("COMPASS_EXTERNAL", "INT8", 1, 0, 2, "", "0 = internal (board orientation), 1 = external (COMPASS_ORIENT applies)"),
) + _xyz("COMPASS_DIA", 1.0, 0.2, 5.0, "", "soft-iron matrix diagonal") \
  + _xyz("COMPASS_ODI", 0.0, -1.0, 1.0, "", "soft-iron matrix off-diagonal (X = xy, Y = xz, Z = yz)") + (
    P("COMPASS_DEV_ID", "INT32", 97539, 0, 2147483647, "",
      "device id of the first compass (SITL's simulated compass; a GCS shows the compass as present)", screen=True),
    P("COMPASS_CAL_FIT", "FLOAT", 16.0, 4.0, 32.0, "mGauss", "largest fit residual a compass calibration accepts"),
    P("COMPASS_OFFS_MAX", "INT16", 1800, 500, 3000, "mGauss", "largest offset a calibration (and pre-arm) accepts"),
    P("COMPASS_ENABLE", "INT8", 1, 0, 1, "", "compass fitted: 0 = no compass reading at all", reboot=True),
    P("COMPASS_SCALE", "FLOAT", 1.0, 0.0, 1.3, "", "scale factor applied to the raw field; 0 = 1"),
)
