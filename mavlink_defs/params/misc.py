"""Vehicle identity, frame, scheduler and sensor-selection parameters (ArduCopter Parameters.cpp)."""

from mavlink_defs.params.param import Param as P

GROUP = "Vehicle, frame, scheduler and sensor selection"

PARAMS = (
    P("SYSID_THISMAV", "INT16", 1, 1, 255, "", "MAVLink system id of this vehicle"),
    P("SYSID_MYGCS", "INT16", 255, 1, 255, "", "MAVLink system id of the ground station allowed to override RC"),
    P("SYSID_ENFORCE", "INT8", 0, 0, 1, "", "1 = only accept MAVLink commands from SYSID_MYGCS"),
    P("FRAME_CLASS", "INT8", 1, 0, 17, "", "frame class: 1 = Quad (the only class emulated)", reboot=True),
    P("FRAME_TYPE", "INT8", 1, 0, 19, "",
      "frame type: 0 = Plus, 1 = X, 2 = V, 3 = H (X/V/H also select the 0.9 factor of the Copter 3.2 gain conversion)",
      reboot=True),
    P("ANGLE_MAX", "INT16", 3000, 1000, 8000, "cdeg", "maximum lean angle in all flight modes"),
    P("SCHED_LOOP_RATE", "INT16", 400, 50, 1000, "Hz", "main loop (rate controller) frequency", reboot=True),
    P("DISARM_DELAY", "INT8", 10, 0, 127, "s", "auto-disarm delay after landing with throttle low; 0 = off"),
    P("THR_DZ", "INT16", 100, 0, 300, "PWM", "throttle stick deadzone around mid-stick in AltHold/Loiter/PosHold"),
    P("GPS_TYPE", "INT8", 1, 0, 30, "", "GPS receiver type: 0 = none, 1 = auto (the simulated receiver)", reboot=True),
    P("GPS_DELAY_MS", "INT16", 100, 0, 250, "ms",
      "GPS lag the estimator compensates (ArduPilot: 0 = receiver default, ~120 ms u-blox); matches SIM_GPS_LAG_MS"),
    P("COMPASS_USE", "INT8", 1, 0, 1, "", "use the (first) compass for yaw"),
    P("AHRS_EKF_TYPE", "INT8", 3, 0, 11, "", "attitude/position estimator: 3 = EKF3 (the emulator runs a simpler filter either way)"),
    P("AHRS_RP_P", "FLOAT", 0.3, 0.05, 1.0, "1/s",
      "complementary-filter roll/pitch correction gain toward the accelerometer (ArduPilot DCM default 0.2)"),
    P("AHRS_YAW_P", "FLOAT", 0.2, 0.05, 1.0, "1/s", "complementary-filter yaw correction gain toward compass/GPS"),
    P("INAV_TC_XY", "FLOAT", 2.5, 0.1, 10.0, "s",
      "horizontal position/velocity filter time constant (Copter 3.x AP_InertialNav name; 4.x uses the EKF)"),
    P("INAV_TC_Z", "FLOAT", 5.0, 0.1, 10.0, "s", "vertical position/velocity filter time constant (Copter 3.x name)"),
    P("AHRS_ORIENTATION", "INT8", 0, 0, 101, "", "board orientation: 0 = none (others are not emulated)", reboot=True),
    P("AHRS_TRIM_X", "FLOAT", 0.0, -0.1745, 0.1745, "rad", "roll trim: board-to-frame level offset"),
    P("AHRS_TRIM_Y", "FLOAT", 0.0, -0.1745, 0.1745, "rad", "pitch trim: board-to-frame level offset"),
    P("AHRS_TRIM_Z", "FLOAT", 0.0, -0.1745, 0.1745, "rad", "yaw trim (unused by ArduCopter, kept for GCS compatibility)"),
    P("EK3_ENABLE", "INT8", 1, 0, 1, "", "enable EKF3", reboot=True),
    P("BRD_SAFETY_DEFLT", "INT8", 0, 0, 1, "", "safety switch state at boot: 0 = disabled (as in SITL)", reboot=True),
    P("BRD_OPTIONS", "INT32", 0, 0, 65535, "", "board options bitmask (accepted for compatibility, no effect here)"),
    P("MIS_TOTAL", "INT16", 0, 0, 32766, "", "number of mission items stored (maintained by the mission code)"),
    P("MIS_RESTART", "INT8", 0, 0, 1, "", "entering AUTO: 0 = resume the mission where it stopped, 1 = restart it from the first command"),
    P("MIS_OPTIONS", "INT16", 0, 0, 7, "", "mission options bitmask: 1 = clear the stored mission at boot (2 and 4 are not emulated)"),
    P("CAM1_TYPE", "INT8", 0, 0, 7, "", "camera 1 type: 0 = none (camera commands do nothing), any other value = a camera that triggers and logs CAM records", reboot=True),
)
