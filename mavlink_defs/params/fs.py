"""Failsafe parameters (ArduCopter Parameters.cpp)."""

from mavlink_defs.params.param import Param as P

GROUP = "Failsafes"

PARAMS = (
    P("FS_THR_ENABLE", "INT8", 1, 0, 7, "", "radio failsafe: 0 = off, 1 = RTL, 2 = continue mission, 3 = land, 4 = SmartRTL or RTL, 5 = SmartRTL or land, 7 = brake or land"),
    P("FS_THR_VALUE", "INT16", 975, 910, 1100, "PWM", "throttle PWM below which the radio failsafe triggers"),
    P("FS_GCS_ENABLE", "INT8", 0, 0, 7, "", "GCS (heartbeat loss) failsafe action: 0 = off, 1 = RTL, 3 = SmartRTL or RTL, 5 = land"),
    P("FS_GCS_TIMEOUT", "FLOAT", 5.0, 2.0, 120.0, "s", "time without GCS heartbeat before the GCS failsafe"),
    P("FS_EKF_ACTION", "INT8", 1, 0, 3, "", "estimator failsafe action: 1 = land, 2 = AltHold, 3 = land even in Stabilize"),
    P("FS_EKF_THRESH", "FLOAT", 0.8, 0.0, 1.0, "", "EKF variance threshold (0.6 strict, 0.8 default, 1.0 relaxed); 0 = off"),
    P("FS_CRASH_CHECK", "INT8", 1, 0, 1, "", "disarm when a crash is detected"),
    P("FS_VIBE_ENABLE", "INT8", 1, 0, 1, "", "vibration failsafe (switch to vibration-resistant altitude hold)"),
    P("FS_OPTIONS", "INT32", 16, 0, 255, "", "failsafe options bitmask: 16 = continue landing on GCS failsafe"),
    P("FS_DR_ENABLE", "INT8", 2, 0, 6, "", "dead-reckoning failsafe action: 2 = RTL"),
    P("FS_DR_TIMEOUT", "INT16", 30, 0, 120, "s", "dead-reckoning timeout"),
)
