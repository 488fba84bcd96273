"""Attitude controller parameters (AC_AttitudeControl, AC_AttitudeControl_Multi, AC_PID).

Defaults are ArduCopter 4.x multicopter defaults. Ranges are wider than ArduPilot's
advisory @Range so that converted Copter 3.2 gains (e.g. the thesis' yaw I of 0.002)
still load, and so that what AUTOTUNE writes fits: angle P up to AUTOTUNE_SP_MAX (40) and the
twitch acceleration it measured (4.5.7's own autotune wrote ATC_ANG_RLL_P 36 and
ATC_ACCEL_R_MAX 315380 on the thesis frame); gains are never negative.
"""

from mavlink_defs.params.param import Param as P

GROUP = "Attitude control (ATC_)"

_AXIS = {"RLL": "roll", "PIT": "pitch", "YAW": "yaw"}
# (P, I, D, IMAX, FLTT, FLTE, FLTD) per axis
_RATE_DEFAULTS = {
    "RLL": (0.135, 0.135, 0.0036, 0.5, 20.0, 0.0, 20.0),
    "PIT": (0.135, 0.135, 0.0036, 0.5, 20.0, 0.0, 20.0),
    "YAW": (0.18, 0.018, 0.0, 0.5, 20.0, 2.5, 20.0),
}


def _rate_pid(ax: str) -> tuple:
    p, i, d, imax, fltt, flte, fltd = _RATE_DEFAULTS[ax]
    a = _AXIS[ax]
    return (
        P(f"ATC_RAT_{ax}_P", "FLOAT", p, 0.0, 2.0, "", f"{a} rate P: motor output (-1..1) per rad/s of rate error"),
        P(f"ATC_RAT_{ax}_I", "FLOAT", i, 0.0, 4.0, "", f"{a} rate I: output per rad of integrated rate error"),
        P(f"ATC_RAT_{ax}_D", "FLOAT", d, 0.0, 0.2, "", f"{a} rate D: output per rad/s/s of rate error change"),
        P(f"ATC_RAT_{ax}_IMAX", "FLOAT", imax, 0.0, 1.0, "", f"{a} rate integrator limit (output units)"),
        P(f"ATC_RAT_{ax}_FF", "FLOAT", 0.0, 0.0, 1.0, "", f"{a} rate feed-forward (output per rad/s of target)"),
        P(f"ATC_RAT_{ax}_FLTT", "FLOAT", fltt, 0.0, 200.0, "Hz", f"{a} rate target low-pass filter; 0 = off"),
        P(f"ATC_RAT_{ax}_FLTE", "FLOAT", flte, 0.0, 200.0, "Hz", f"{a} rate error low-pass filter; 0 = off"),
        P(f"ATC_RAT_{ax}_FLTD", "FLOAT", fltd, 0.0, 200.0, "Hz", f"{a} rate derivative low-pass filter; 0 = off"),
        P(f"ATC_RAT_{ax}_SMAX", "FLOAT", 0.0, 0.0, 200.0, "", f"{a} rate output slew-rate limit; 0 = off"),
        P(f"ATC_RAT_{ax}_PDMX", "FLOAT", 0.0, 0.0, 1.0, "", f"{a} rate limit on P + D output; 0 = no limit"),
        P(f"ATC_RAT_{ax}_D_FF", "FLOAT", 0.0, 0.0, 0.02, "", f"{a} rate derivative feed-forward (output per rad/s/s of target change)"),
    )


PARAMS = (
    P("ATC_ANG_RLL_P", "FLOAT", 4.5, 0.5, 40.0, "1/s", "roll angle P: target rate (rad/s) per rad of angle error"),
    P("ATC_ANG_PIT_P", "FLOAT", 4.5, 0.5, 40.0, "1/s", "pitch angle P: target rate (rad/s) per rad of angle error"),
    P("ATC_ANG_YAW_P", "FLOAT", 4.5, 0.5, 40.0, "1/s", "yaw angle P: target rate (rad/s) per rad of heading error"),
) + _rate_pid("RLL") + _rate_pid("PIT") + _rate_pid("YAW") + (
    P("ATC_ACCEL_R_MAX", "FLOAT", 110000.0, 0.0, 720000.0, "cdeg/s/s", "roll acceleration limit for input shaping; 0 = off"),
    P("ATC_ACCEL_P_MAX", "FLOAT", 110000.0, 0.0, 720000.0, "cdeg/s/s", "pitch acceleration limit for input shaping; 0 = off"),
    P("ATC_ACCEL_Y_MAX", "FLOAT", 27000.0, 0.0, 720000.0, "cdeg/s/s", "yaw acceleration limit for input shaping; 0 = off"),
    P("ATC_RATE_FF_ENAB", "INT8", 1, 0, 1, "", "body-rate feed-forward and input shaping on/off"),
    P("ATC_INPUT_TC", "FLOAT", 0.15, 0.0, 1.0, "s", "attitude input time constant (lower = crisper stick response)"),
    P("ATC_SLEW_YAW", "FLOAT", 6000.0, 500.0, 18000.0, "cdeg/s", "yaw target slew rate in autonomous modes"),
    P("ATC_ANG_LIM_TC", "FLOAT", 1.0, 0.5, 10.0, "s", "time constant of the lean-angle limit when throttle saturates"),
    P("ATC_RATE_R_MAX", "FLOAT", 0.0, 0.0, 1080.0, "deg/s", "maximum roll rate target; 0 = no limit"),
    P("ATC_RATE_P_MAX", "FLOAT", 0.0, 0.0, 1080.0, "deg/s", "maximum pitch rate target; 0 = no limit"),
    P("ATC_RATE_Y_MAX", "FLOAT", 0.0, 0.0, 1080.0, "deg/s", "maximum yaw rate target; 0 = no limit"),
    P("ATC_THR_MIX_MIN", "FLOAT", 0.1, 0.1, 0.25, "", "throttle-vs-attitude priority while landing"),
    P("ATC_THR_MIX_MAX", "FLOAT", 0.5, 0.5, 0.9, "", "throttle-vs-attitude priority in active flight"),
    P("ATC_THR_MIX_MAN", "FLOAT", 0.1, 0.1, 0.9, "", "throttle-vs-attitude priority with manual throttle"),
    P("ATC_LAND_R_MULT", "FLOAT", 1.0, 0.25, 1.0, "", "roll gain multiplier while landed"),
    P("ATC_LAND_P_MULT", "FLOAT", 1.0, 0.25, 1.0, "", "pitch gain multiplier while landed"),
    P("ATC_LAND_Y_MULT", "FLOAT", 1.0, 0.25, 1.0, "", "yaw gain multiplier while landed"),
    P("ATC_ANGLE_BOOST", "INT8", 1, 0, 1, "", "raise throttle to compensate for lean angle"),
)
