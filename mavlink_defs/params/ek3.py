"""EKF3 parameters (AP_NavEKF3). The emulator's estimator is a complementary filter
(fc/estimator.py, tuned by AHRS_RP_P, AHRS_YAW_P, INAV_TC_XY/Z), not an EKF: the EK3_ rows a user
tunes are published screen-only, with ArduCopter's defaults, so the EKF pages and saved
parameter files of a real vehicle load; changing them has no effect here."""

from mavlink_defs.params.param import Param as P

GROUP = "EKF3 (EK3_)"

_NOISE = (  # (suffix, type, default, lo, hi, units, what)
    ("VELNE_M_NSE", "FLOAT", 0.3, 0.05, 5.0, "m/s", "GPS horizontal velocity noise"),
    ("VELD_M_NSE", "FLOAT", 0.5, 0.05, 5.0, "m/s", "GPS vertical velocity noise"),
    ("VEL_I_GATE", "INT16", 500, 100, 1000, "", "GPS velocity innovation gate (% of a sigma)"),
    ("POSNE_M_NSE", "FLOAT", 0.5, 0.1, 10.0, "m", "GPS horizontal position noise"),
    ("POS_I_GATE", "INT16", 500, 100, 1000, "", "GPS position innovation gate"),
    ("GLITCH_RAD", "INT8", 25, 10, 100, "m", "GPS glitch radius"),
    ("ALT_M_NSE", "FLOAT", 2.0, 0.1, 100.0, "m", "altitude measurement noise"),
    ("HGT_I_GATE", "INT16", 500, 100, 1000, "", "height innovation gate"),
    ("HGT_DELAY", "INT16", 60, 0, 250, "ms", "height measurement delay"),
    ("MAG_M_NSE", "FLOAT", 0.05, 0.01, 0.5, "Gauss", "magnetometer noise"),
    ("MAG_CAL", "INT8", 3, 0, 6, "", "magnetometer learning mode"),
    ("MAG_I_GATE", "INT16", 300, 100, 1000, "", "magnetometer innovation gate"),
    ("GYRO_P_NSE", "FLOAT", 0.015, 0.0001, 0.1, "rad/s", "rate gyro process noise"),
    ("ACC_P_NSE", "FLOAT", 0.35, 0.01, 1.0, "m/s/s", "accelerometer process noise"),
    ("GBIAS_P_NSE", "FLOAT", 0.001, 0.00001, 0.001, "rad/s/s", "gyro bias process noise"),
    ("ABIAS_P_NSE", "FLOAT", 0.02, 0.00001, 0.02, "m/s/s/s", "accelerometer bias process noise"),
    ("WIND_P_NSE", "FLOAT", 0.2, 0.01, 2.0, "m/s/s", "wind process noise"),
    ("GPS_CHECK", "INT8", 31, 0, 127, "", "GPS pre-flight checks bitmask"),
    ("IMU_MASK", "INT8", 3, 1, 127, "", "IMUs a filter core runs on"),
    ("CHECK_SCALE", "INT16", 100, 50, 200, "%", "scale of the GPS pre-flight check thresholds"),
    ("YAW_M_NSE", "FLOAT", 0.5, 0.05, 1.0, "rad", "yaw measurement noise"),
    ("YAW_I_GATE", "INT16", 300, 100, 1000, "", "yaw innovation gate"),
    ("SRC1_POSXY", "INT8", 3, 0, 6, "", "position NE source: 3 = GPS"),
    ("SRC1_VELXY", "INT8", 3, 0, 6, "", "velocity NE source: 3 = GPS"),
    ("SRC1_POSZ", "INT8", 1, 0, 6, "", "position D source: 1 = baro"),
    ("SRC1_VELZ", "INT8", 3, 0, 6, "", "velocity D source: 3 = GPS"),
    ("SRC1_YAW", "INT8", 1, 0, 8, "", "yaw source: 1 = compass"),
)

PARAMS = (P("EK3_ENABLE", "INT8", 1, 0, 1, "", "enable EKF3", reboot=True),) + tuple(
    P(f"EK3_{suffix}", typ, default, lo, hi, units, what, screen=True)
    for suffix, typ, default, lo, hi, units, what in _NOISE)
