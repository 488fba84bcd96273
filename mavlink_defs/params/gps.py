"""GPS receiver parameters (AP_GPS, first receiver). Most are the receiver's configuration,
which the simulated receiver does not have: screen-only, so the GPS setup screen works."""

from mavlink_defs.params.param import Param as P

GROUP = "GPS (GPS_)"

PARAMS = (
    P("GPS_TYPE", "INT8", 1, 0, 30, "", "GPS receiver type: 0 = none, 1 = auto (the simulated receiver)", reboot=True),
    P("GPS_TYPE2", "INT8", 0, 0, 0, "", "second receiver type (none is simulated, so only 0)", screen=True),
    P("GPS_NAVFILTER", "INT8", 8, 0, 8, "", "receiver navigation filter (8 = airborne 4G)", screen=True),
    P("GPS_AUTO_SWITCH", "INT8", 1, 0, 4, "", "receiver switching/blending (one receiver simulated)", screen=True),
    P("GPS_MIN_DGPS", "INT8", 100, 0, 100, "", "minimum DGPS fix (unused, as in 4.5)", screen=True),
    P("GPS_SBAS_MODE", "INT8", 2, 0, 2, "", "SBAS: 0 = off, 1 = on, 2 = receiver default", screen=True),
    P("GPS_MIN_ELEV", "INT8", -100, -100, 90, "deg", "minimum satellite elevation; -100 = receiver default",
      screen=True),
    P("GPS_GNSS_MODE", "INT8", 0, 0, 127, "", "GNSS constellations bitmask; 0 = receiver default", screen=True),
    P("GPS_SAVE_CFG", "INT8", 2, 0, 2, "", "save configuration in the receiver", screen=True),
    P("GPS_AUTO_CONFIG", "INT8", 1, 0, 2, "", "configure the receiver automatically", screen=True),
    P("GPS_RATE_MS", "INT16", 200, 50, 200, "ms", "receiver update period (the simulated rate is SIM_GPS_HZ)",
      screen=True),
) + tuple(P(f"GPS_POS1_{ax}", "FLOAT", 0.0, -5.0, 5.0, "m", f"antenna position from the centre of gravity, body {ax}",
            screen=True) for ax in "XYZ") + (
    P("GPS_DELAY_MS", "INT16", 0, 0, 250, "ms",
      "GPS lag the estimator compensates: 0 = the receiver's (the simulated receiver's 100 ms, SIM_GPS_LAG_MS)"),
    P("GPS_HDOP_GOOD", "INT16", 140, 100, 900, "",
      "HDOP x 100 below which the fix is good for arming (the simulated receiver reports 0.7)"),
)
