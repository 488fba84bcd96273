"""Rangefinder (AP_RangeFinder, first instance). No rangefinder is simulated: RNGFND1_TYPE is
published (only 0 accepted) so a ground station's rangefinder screen shows "none"."""

from mavlink_defs.params.param import Param as P

GROUP = "Rangefinder (RNGFND1_)"

PARAMS = (
    P("RNGFND1_TYPE", "INT8", 0, 0, 0, "", "rangefinder type: 0 = none (no rangefinder is simulated)", screen=True),
)
