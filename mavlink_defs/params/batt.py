"""Battery monitor and battery failsafe parameters (AP_BattMonitor, first monitor)."""

from mavlink_defs.params.param import Param as P

GROUP = "Battery monitor (BATT_)"

PARAMS = (
    P("BATT_MONITOR", "INT8", 4, 0, 30, "", "monitor type: 0 = none, 3 = voltage, 4 = voltage and current (SITL copter.parm value)", reboot=True),
    P("BATT_CAPACITY", "INT32", 3300, 0, 1000000, "mAh", "pack capacity, for remaining % and the mAh failsafes"),
    P("BATT_LOW_VOLT", "FLOAT", 10.5, 0.0, 100.0, "V", "low-battery voltage (sag-compensated); 0 = off"),
    P("BATT_CRT_VOLT", "FLOAT", 0.0, 0.0, 100.0, "V", "critical-battery voltage; 0 = off"),
    P("BATT_LOW_MAH", "FLOAT", 0.0, 0.0, 1000000.0, "mAh", "remaining capacity that triggers the low failsafe; 0 = off"),
    P("BATT_CRT_MAH", "FLOAT", 0.0, 0.0, 1000000.0, "mAh", "remaining capacity that triggers the critical failsafe; 0 = off"),
    P("BATT_FS_LOW_ACT", "INT8", 0, 0, 5, "", "low-battery action: 0 = warn, 1 = land, 2 = RTL, 3 = SmartRTL or RTL, 4 = SmartRTL or land, 5 = terminate"),
    P("BATT_FS_CRT_ACT", "INT8", 0, 0, 5, "", "critical-battery action (same values as BATT_FS_LOW_ACT)"),
    P("BATT_FS_VOLTSRC", "INT8", 0, 0, 1, "", "failsafe voltage source: 0 = raw, 1 = sag-compensated"),
    P("BATT_LOW_TIMER", "INT8", 10, 0, 120, "s", "time below a threshold before the failsafe triggers"),
    P("BATT_ARM_VOLT", "FLOAT", 0.0, 0.0, 100.0, "V", "minimum voltage to arm; 0 = no check"),
    P("BATT_ARM_MAH", "INT32", 0, 0, 1000000, "mAh", "minimum remaining capacity to arm; 0 = no check"),
)
