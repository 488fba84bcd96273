"""AUTOTUNE parameters (AC_AutoTune_Multi var_info, ArduCopter 4.5.7 names and defaults)."""

from mavlink_defs.params.param import Param as P

GROUP = "AutoTune (AUTOTUNE_)"

PARAMS = (
    P("AUTOTUNE_AXES", "INT8", 7, 0, 7, "", "axes to tune, bitmask: 1 roll, 2 pitch, 4 yaw"),
    P("AUTOTUNE_AGGR", "FLOAT", 0.1, 0.05, 0.2, "",
      "aggressiveness: the bounce back (share of the twitch rate) that sets the rate D"),
    P("AUTOTUNE_MIN_D", "FLOAT", 0.001, 0.0, 0.006, "", "the smallest rate D the tune may choose"),
)
