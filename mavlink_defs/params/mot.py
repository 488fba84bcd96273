"""Motor output, thrust linearisation and battery compensation (AP_MotorsMulticopter)."""

from mavlink_defs.params.param import Param as P

GROUP = "Motors (MOT_)"

PARAMS = (
    P("MOT_SPIN_ARM", "FLOAT", 0.10, 0.0, 0.2, "", "motor output when armed and idle (fraction of the PWM range); <= MOT_SPIN_MIN"),
    P("MOT_SPIN_MIN", "FLOAT", 0.15, 0.0, 0.3, "", "lowest output in flight (fraction of the PWM range)"),
    P("MOT_SPIN_MAX", "FLOAT", 0.95, 0.9, 1.0, "", "output at full thrust (fraction of the PWM range)"),
    P("MOT_THST_EXPO", "FLOAT", 0.65, -1.0, 1.0, "", "thrust curve: 0 = thrust linear in output, 1 = quadratic"),
    P("MOT_THST_HOVER", "FLOAT", 0.35, 0.125, 0.6875, "", "hover throttle (0..1), learned in flight if MOT_HOVER_LEARN = 2"),
    P("MOT_HOVER_LEARN", "INT8", 2, 0, 2, "", "hover-throttle learning: 0 = off, 1 = learn, 2 = learn and save"),
    P("MOT_BAT_VOLT_MAX", "FLOAT", 0.0, 0.0, 53.0, "V", "battery voltage for gain compensation at full charge; 0 = compensation off"),
    P("MOT_BAT_VOLT_MIN", "FLOAT", 0.0, 0.0, 42.0, "V", "battery voltage for gain compensation when depleted (floored at 0.6 x MAX)"),
    P("MOT_BAT_CURR_MAX", "FLOAT", 0.0, 0.0, 200.0, "A", "current limit; 0 = off"),
    P("MOT_BAT_CURR_TC", "FLOAT", 5.0, 0.0, 10.0, "s", "time constant of the current limiter"),
    P("MOT_BAT_IDX", "INT8", 0, 0, 9, "", "battery monitor used for compensation (0 = first)"),
    P("MOT_PWM_TYPE", "INT8", 0, 0, 9, "", "ESC protocol: 0 = normal PWM (the only one emulated)", reboot=True),
    P("MOT_PWM_MIN", "INT16", 1000, 0, 2000, "PWM", "PWM at zero output (>= 1 and < MOT_PWM_MAX to arm; 3.x used RC3_MIN for 0)"),
    P("MOT_PWM_MAX", "INT16", 2000, 0, 2200, "PWM", "PWM at full output (3.x used RC3_MAX for 0)"),
    P("MOT_YAW_HEADROOM", "INT16", 200, 0, 500, "PWM", "output reserved for yaw before roll/pitch are scaled back"),
    P("MOT_SPOOL_TIME", "FLOAT", 0.5, 0.0, 2.0, "s", "time to spool from MOT_SPIN_ARM to MOT_SPIN_MIN after arming/takeoff"),
    P("MOT_SPOOL_TIM_DN", "FLOAT", 0.0, 0.0, 2.0, "s", "spool-down time; 0 = MOT_SPOOL_TIME"),
    P("MOT_SAFE_TIME", "FLOAT", 1.0, 0.0, 5.0, "s", "time outputs stay at MOT_PWM_MIN when going into safety/disarm"),
    P("MOT_SAFE_DISARM", "INT8", 0, 0, 1, "", "1 = no PWM output while disarmed"),
    P("MOT_SLEW_UP_TIME", "FLOAT", 0.0, 0.0, 0.5, "s", "minimum time for an output to go from 0 to full; 0 = no limit"),
    P("MOT_SLEW_DN_TIME", "FLOAT", 0.0, 0.0, 0.5, "s", "minimum time for an output to go from full to 0; 0 = no limit"),
)
