"""Acro-mode rate and expo parameters (ArduCopter Parameters.cpp, Copter 4.3+ names)."""

from mavlink_defs.params.param import Param as P

GROUP = "Acro mode"

PARAMS = (
    P("ACRO_RP_RATE", "FLOAT", 360.0, 1.0, 1080.0, "deg/s", "roll/pitch rate at full stick in Acro and Sport"),
    P("ACRO_Y_RATE", "FLOAT", 202.5, 1.0, 360.0, "deg/s", "yaw rate at full stick in Acro"),
    P("ACRO_RP_EXPO", "FLOAT", 0.3, -0.5, 0.95, "", "roll/pitch stick expo in Acro"),
    P("ACRO_Y_EXPO", "FLOAT", 0.0, -1.0, 0.95, "", "yaw stick expo in Acro"),
    P("ACRO_RP_RATE_TC", "FLOAT", 0.0, 0.0, 1.0, "s", "roll/pitch rate input time constant; 0 = none"),
    P("ACRO_Y_RATE_TC", "FLOAT", 0.0, 0.0, 1.0, "s", "yaw rate input time constant; 0 = none"),
    P("ACRO_TRAINER", "INT8", 2, 0, 2, "", "0 = off, 1 = self-levelling, 2 = self-levelling and lean-angle limited"),
    P("ACRO_BAL_ROLL", "FLOAT", 1.0, 0.0, 3.0, "", "self-levelling strength on roll"),
    P("ACRO_BAL_PITCH", "FLOAT", 1.0, 0.0, 3.0, "", "self-levelling strength on pitch"),
    P("ACRO_THR_MID", "FLOAT", 0.0, 0.0, 1.0, "", "mid-stick throttle in Acro; 0 = MOT_THST_HOVER"),
    P("ACRO_OPTIONS", "INT8", 0, 0, 3, "", "Acro options bitmask: 1 = air-mode, 2 = rate loop only"),
)
