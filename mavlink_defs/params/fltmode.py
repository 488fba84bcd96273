"""Flight-mode switch parameters (ArduCopter Parameters.cpp). Mode numbers are ArduCopter's (mode.h)."""

from mavlink_defs.params.param import Param as P

GROUP = "Flight-mode switch"

PARAMS = (
    P("FLTMODE_CH", "INT8", 5, 0, 16, "", "RC channel that selects the flight mode; 0 = none"),
) + tuple(
    P(f"FLTMODE{i}", "INT8", 0, 0, 29, "", f"flight mode for switch position {i} (0 = STABILIZE, 2 = ALT_HOLD, 5 = LOITER, 6 = RTL, 9 = LAND ...)")
    for i in range(1, 7)
)
