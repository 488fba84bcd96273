"""Landing, RTL, waypoint navigation, loiter and fence parameters (ArduCopter, AC_WPNav, AC_Loiter, AC_Fence)."""

from mavlink_defs.params.param import Param as P

GROUP = "Landing, RTL, waypoint navigation, loiter and fence"

PARAMS = (
    P("LAND_SPEED", "INT16", 50, 30, 200, "cm/s", "descent speed for the final stage of landing"),
    P("LAND_SPEED_HIGH", "INT16", 0, 0, 500, "cm/s", "descent speed above LAND_ALT_LOW; 0 = WPNAV_SPEED_DN"),
    P("LAND_ALT_LOW", "INT16", 1000, 100, 10000, "cm", "altitude below which LAND_SPEED is used"),
    P("LAND_REPOSITION", "INT8", 1, 0, 1, "", "allow pilot repositioning during landing"),
    P("RTL_ALT", "INT32", 1500, 0, 300000, "cm", "minimum altitude for the return leg; 0 = current altitude"),
    P("RTL_ALT_FINAL", "INT16", 0, 0, 1000, "cm", "final RTL altitude; 0 = land"),
    P("RTL_CLIMB_MIN", "INT16", 0, 0, 3000, "cm", "minimum climb before the return leg"),
    P("RTL_CONE_SLOPE", "FLOAT", 3.0, 0.0, 10.0, "", "RTL cone slope; 0 = disabled"),
    P("RTL_SPEED", "INT16", 0, 0, 2000, "cm/s", "horizontal return speed; 0 = WPNAV_SPEED"),
    P("RTL_LOIT_TIME", "INT32", 5000, 0, 60000, "ms", "time to loiter above home before descending"),
    P("RTL_ALT_TYPE", "INT8", 0, 0, 1, "", "RTL altitude frame: 0 = relative to home, 1 = terrain"),
    P("RTL_OPTIONS", "INT32", 0, 0, 255, "", "RTL options bitmask"),
    P("WP_YAW_BEHAVIOR", "INT8", 2, 0, 4, "", "yaw in Auto/Guided: 0 = fixed, 1 = face next WP, 2 = face next WP except RTL, 3 = along GPS course, 4 = look ahead"),
    P("WPNAV_SPEED", "FLOAT", 1000.0, 20.0, 2000.0, "cm/s", "horizontal waypoint speed"),
    P("WPNAV_SPEED_UP", "FLOAT", 250.0, 10.0, 1000.0, "cm/s", "climb speed during missions"),
    P("WPNAV_SPEED_DN", "FLOAT", 150.0, 10.0, 500.0, "cm/s", "descent speed during missions"),
    P("WPNAV_ACCEL", "FLOAT", 250.0, 50.0, 500.0, "cm/s/s", "horizontal waypoint acceleration"),
    P("WPNAV_ACCEL_Z", "FLOAT", 100.0, 50.0, 500.0, "cm/s/s", "vertical waypoint acceleration"),
    P("WPNAV_RADIUS", "FLOAT", 200.0, 5.0, 1000.0, "cm", "distance at which a waypoint counts as reached"),
    P("WPNAV_JERK", "FLOAT", 1.0, 1.0, 20.0, "m/s/s/s", "horizontal waypoint jerk"),
    P("WPNAV_RFND_USE", "INT8", 1, 0, 1, "", "use the rangefinder for terrain following"),
    P("WPNAV_TER_MARGIN", "FLOAT", 10.0, 0.1, 100.0, "m", "terrain-following margin"),
    P("LOIT_SPEED", "FLOAT", 1250.0, 20.0, 3500.0, "cm/s", "maximum horizontal speed in Loiter"),
    P("LOIT_ACC_MAX", "FLOAT", 500.0, 100.0, 981.0, "cm/s/s", "maximum correction acceleration in Loiter"),
    P("LOIT_ANG_MAX", "FLOAT", 0.0, 0.0, 45.0, "deg", "maximum pilot lean angle in Loiter; 0 = 2/3 of PSC_ANGLE_MAX or ANGLE_MAX"),
    P("LOIT_BRK_ACCEL", "FLOAT", 250.0, 25.0, 250.0, "cm/s/s", "braking acceleration after the sticks centre"),
    P("LOIT_BRK_JERK", "FLOAT", 500.0, 500.0, 5000.0, "cm/s/s/s", "braking jerk"),
    P("LOIT_BRK_DELAY", "FLOAT", 1.0, 0.0, 2.0, "s", "delay before braking starts"),
    P("FENCE_ENABLE", "INT8", 0, 0, 1, "", "enable the geofence (MAV_CMD_DO_FENCE_ENABLE switches it without saving)"),
    P("FENCE_TYPE", "INT8", 7, 0, 15, "", "fence types bitmask: 1 = max altitude, 2 = circle around home, 4 = inclusion/exclusion polygons and circles (fence items), 8 = min altitude"),
    P("FENCE_ACTION", "INT8", 1, 0, 5, "", "breach action: 0 = report only, 1 = RTL or land, 2 = always land, 3 = SmartRTL or RTL or land, 4 = brake or land, 5 = SmartRTL or land"),
    P("FENCE_ALT_MAX", "FLOAT", 100.0, 10.0, 1000.0, "m", "maximum altitude above home"),
    P("FENCE_ALT_MIN", "FLOAT", -10.0, -100.0, 100.0, "m", "minimum altitude above home (acts once the vehicle was above it plus FENCE_MARGIN)"),
    P("FENCE_RADIUS", "FLOAT", 300.0, 30.0, 10000.0, "m", "circular fence radius around home (ArduPilot's SITL copter.parm sets 150)"),
    P("FENCE_MARGIN", "FLOAT", 2.0, 1.0, 10.0, "m", "distance to keep from the fence: pre-arm checks (a breach is on the fence itself)"),
)
