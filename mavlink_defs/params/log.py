"""On-board (DataFlash) logging parameters (AP_Logger, ArduCopter LOG_BITMASK)."""

from mavlink_defs.params.param import Param as P

GROUP = "Logging"

PARAMS = (
    # ArduCopter's default 180222 plus ATTITUDE_FAST and IMU_FAST: IMU, RATE, ATT, PIDs and RCOU
    # at the 400 Hz loop rate, so logs are fit for model identification.
    P("LOG_BITMASK", "INT32", 442367, 0, 2147483647, "",
      "what to log (default: ArduCopter's 180222 + ATTITUDE_FAST + IMU_FAST): 1 = ATTITUDE_FAST (ATT/RATE at loop rate), 2 = ATTITUDE_MED, 4 = GPS, 8 = PM, 16 = CTUN, "
      "32 = NTUN, 64 = RCIN, 128 = IMU, 256 = CMD, 512 = CURRENT, 1024 = RCOUT, 2048 = OPTFLOW, 4096 = PID, "
      "8192 = COMPASS, 32768 = CAMERA, 131072 = MOTBATT, 262144 = IMU_FAST, 524288 = IMU_RAW"),
    P("LOG_DISARMED", "INT8", 0, 0, 3, "", "log while disarmed: 0 = no, 1 = yes"),
    P("LOG_BACKEND_TYPE", "INT8", 1, 0, 7, "", "log backends bitmask: 1 = file", reboot=True),
    P("LOG_FILE_BUFSIZE", "INT16", 200, 4, 1000, "kB", "log write buffer size", reboot=True),
    P("LOG_FILE_DSRMROT", "INT8", 0, 0, 1, "", "start a new log file at each disarm"),
    P("LOG_FILE_TIMEOUT", "INT16", 5, 0, 60, "s", "close the log file after this long with no writes"),
    P("LOG_FILE_RATEMAX", "FLOAT", 0.0, 0.0, 1000.0, "Hz", "maximum rate per streaming message; 0 = no limit"),
    P("LOG_REPLAY", "INT8", 0, 0, 1, "", "log the EKF replay messages (there is no EKF: screen-only)", screen=True),
    P("LOG_MAV_BUFSIZE", "INT8", 8, 1, 64, "kB", "MAVLink log backend buffer (no MAVLink backend: screen-only)",
      screen=True),
    P("LOG_FILE_MB_FREE", "INT16", 500, 10, 1000, "MB", "free space kept on the log disk (not checked: screen-only)",
      screen=True),
    P("LOG_MAV_RATEMAX", "FLOAT", 0.0, 0.0, 1000.0, "Hz", "rate limit of the MAVLink backend (none: screen-only)",
      screen=True),
    P("LOG_BLK_RATEMAX", "FLOAT", 0.0, 0.0, 1000.0, "Hz", "rate limit of the block backend (none: screen-only)",
      screen=True),
    P("LOG_DARM_RATEMAX", "FLOAT", 0.0, 0.0, 1000.0, "Hz", "rate limit while disarmed (not applied: screen-only)",
      screen=True),
    P("LOG_MAX_FILES", "INT16", 500, 2, 1000, "", "number of log files kept", reboot=True),
)
