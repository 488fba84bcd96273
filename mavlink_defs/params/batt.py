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
    P("BATT_SERIAL_NUM", "INT32", -1, -1, 2147483647, "", "battery serial number (reported, no effect)", screen=True),
    P("BATT_OPTIONS", "INT32", 0, 0, 0, "", "monitor options (none emulated, so only 0)", screen=True),
    # the analog monitor: the simulated power module presents V / 10.1 and I / 17 at its pins
    # (sensors.POWER_MODULE_*); reading = (pin - offset) x multiplier, as AP_BattMonitor_Analog
    P("BATT_VOLT_PIN", "INT8", 13, -1, 127, "", "voltage sense pin (SITL's; the simulated monitor has one)", screen=True),
    P("BATT_CURR_PIN", "INT8", 12, -1, 127, "", "current sense pin (SITL's; the simulated monitor has one)", screen=True),
    P("BATT_VOLT_MULT", "FLOAT", 10.1, 0.0, 100.0, "", "voltage divider: reading = (pin V - BATT_VLT_OFFSET) x this"),
    P("BATT_AMP_PERVLT", "FLOAT", 17.0, 0.0, 500.0, "A/V", "current sensor: reading = (pin V - BATT_AMP_OFFSET) x this"),
    P("BATT_AMP_OFFSET", "FLOAT", 0.0, -5.0, 5.0, "V", "current sensor pin voltage at zero current"),
    P("BATT_VLT_OFFSET", "FLOAT", 0.0, -5.0, 5.0, "V", "voltage sensor pin offset"),
)
