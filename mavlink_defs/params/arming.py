"""Arming check parameters (AP_Arming)."""

from mavlink_defs.params.param import Param as P

GROUP = "Arming"

PARAMS = (
    P("ARMING_CHECK", "INT32", 1, 0, 2147483647, "", "pre-arm checks bitmask: 1 = all, 0 = none (else individual check bits)"),
    P("ARMING_RUDDER", "INT8", 2, 0, 2, "", "stick arming: 0 = off, 1 = arm only, 2 = arm and disarm"),
    P("ARMING_ACCTHRESH", "FLOAT", 0.75, 0.25, 3.0, "m/s/s", "accelerometer consistency threshold for the pre-arm check"),
    P("ARMING_MIS_ITEMS", "INT32", 0, 0, 7, "",
      "mission items required to arm (bitmask: 1 = land, 2 = VTOL land, 4 = DO_LAND_START); not checked here",
      screen=True),
    P("ARMING_MAGTHRESH", "INT16", 100, 0, 500, "mGauss",
      "largest disagreement between compasses (one compass is simulated, so nothing to compare)", screen=True),
    P("ARMING_OPTIONS", "INT32", 0, 0, 255, "", "arming options bitmask"),
)
