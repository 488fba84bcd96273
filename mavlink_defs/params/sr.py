"""Per-link telemetry stream rates SRn_* (GCS_MAVLink_Parameters.cpp; Copter default 0 = silent until asked).

ArduPilot 4.7 renames these MAVn_* (n = channel + 1); this table keeps the <= 4.6 names.
"""

from mavlink_defs.params.param import Param as P

GROUP = "Telemetry stream rates (SRn_)"

# (suffix, MAV_DATA_STREAM it drives, what it carries on a copter)
STREAMS = (
    ("RAW_SENS", "RAW_SENSORS", "RAW_IMU, SCALED_PRESSURE (one IMU, one baro)"),
    ("EXT_STAT", "EXTENDED_STATUS", "SYS_STATUS, POWER_STATUS, MEMINFO, MISSION_CURRENT, GPS_RAW_INT, NAV_CONTROLLER_OUTPUT"),
    ("RC_CHAN", "RC_CHANNELS", "SERVO_OUTPUT_RAW, RC_CHANNELS"),
    ("RAW_CTRL", "RAW_CONTROLLER", "nothing on a copter"),
    ("POSITION", "POSITION", "GLOBAL_POSITION_INT, LOCAL_POSITION_NED"),
    ("EXTRA1", "EXTRA1", "ATTITUDE, SIMSTATE, AHRS2"),
    ("EXTRA2", "EXTRA2", "VFR_HUD"),
    ("EXTRA3", "EXTRA3", "AHRS, SYSTEM_TIME, BATTERY_STATUS, EKF_STATUS_REPORT, VIBRATION, ESC_TELEMETRY_1_TO_4"),
    ("PARAMS", "PARAMS", "paced PARAM_VALUE during a parameter download"),
    ("ADSB", "ADSB", "ADSB_VEHICLE"),
)

PARAMS = tuple(
    P(f"SR{link}_{suffix}", "INT16", 0, 0, 50, "Hz", f"link {link} {stream} stream rate: {carries}")
    for link in range(7)
    for suffix, stream, carries in STREAMS
)
