"""Pilot input shaping parameters (ArduCopter Parameters.cpp)."""

from mavlink_defs.params.param import Param as P

GROUP = "Pilot input"

PARAMS = (
    P("PILOT_SPEED_UP", "INT16", 250, 50, 500, "cm/s", "maximum climb rate commanded by the throttle stick"),
    P("PILOT_SPEED_DN", "INT16", 0, 0, 500, "cm/s", "maximum descent rate; 0 = PILOT_SPEED_UP"),
    P("PILOT_ACCEL_Z", "INT16", 250, 50, 500, "cm/s/s", "vertical acceleration used by altitude-holding modes"),
    P("PILOT_Y_RATE", "FLOAT", 202.5, 1.0, 360.0, "deg/s", "yaw rate at full stick in non-Acro modes"),
    P("PILOT_Y_EXPO", "FLOAT", 0.0, -0.5, 1.0, "", "yaw stick expo in non-Acro modes"),
    P("PILOT_Y_RATE_TC", "FLOAT", 0.0, 0.0, 1.0, "s", "yaw rate input time constant; 0 = none"),
    P("PILOT_TKOFF_ALT", "FLOAT", 0.0, 0.0, 1000.0, "cm", "altitude to climb to on a pilot takeoff"),
    P("PILOT_THR_FILT", "FLOAT", 0.0, 0.0, 10.0, "Hz", "throttle stick low-pass filter; 0 = off"),
    P("PILOT_THR_BHV", "INT16", 0, 0, 7, "", "throttle behaviour bitmask: 1 = feedback from mid stick, 2 = high throttle cancels landing, 4 = disarm on land detection"),
)
