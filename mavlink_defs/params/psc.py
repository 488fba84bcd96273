"""Position controller parameters (AC_PosControl, copter defaults, Copter 4.x names before 4.7)."""

from mavlink_defs.params.param import Param as P

GROUP = "Position control (PSC_)"

PARAMS = (
    P("PSC_POSZ_P", "FLOAT", 1.0, 0.0, 5.0, "1/s", "altitude P: climb rate (m/s) per m of altitude error"),
    P("PSC_VELZ_P", "FLOAT", 5.0, 0.0, 20.0, "1/s", "climb-rate P: acceleration (m/s/s) per m/s of climb-rate error"),
    P("PSC_VELZ_I", "FLOAT", 0.0, 0.0, 10.0, "", "climb-rate I"),
    P("PSC_VELZ_D", "FLOAT", 0.0, 0.0, 2.0, "", "climb-rate D"),
    P("PSC_VELZ_IMAX", "FLOAT", 1000.0, 0.0, 10000.0, "cm/s/s", "climb-rate integrator limit"),
    P("PSC_VELZ_FLTE", "FLOAT", 5.0, 0.0, 100.0, "Hz", "climb-rate error low-pass filter"),
    P("PSC_VELZ_FLTD", "FLOAT", 5.0, 0.0, 100.0, "Hz", "climb-rate derivative low-pass filter"),
    P("PSC_VELZ_FF", "FLOAT", 0.0, 0.0, 1.0, "", "climb-rate feed-forward"),
    P("PSC_ACCZ_P", "FLOAT", 0.5, 0.0, 3.0, "", "vertical-acceleration P: throttle (0..1) = P x error (cm/s/s) / 1000"),
    P("PSC_ACCZ_I", "FLOAT", 1.0, 0.0, 6.0, "", "vertical-acceleration I"),
    P("PSC_ACCZ_D", "FLOAT", 0.0, 0.0, 1.0, "", "vertical-acceleration D"),
    P("PSC_ACCZ_IMAX", "FLOAT", 800.0, 0.0, 1000.0, "d%", "vertical-acceleration integrator limit (tenths of a percent of throttle)"),
    P("PSC_ACCZ_FF", "FLOAT", 0.0, 0.0, 1.0, "", "vertical-acceleration feed-forward"),
    P("PSC_ACCZ_FLTT", "FLOAT", 0.0, 0.0, 100.0, "Hz", "vertical-acceleration target low-pass filter; 0 = off"),
    P("PSC_ACCZ_FLTE", "FLOAT", 20.0, 0.0, 100.0, "Hz", "vertical-acceleration error low-pass filter"),
    P("PSC_ACCZ_FLTD", "FLOAT", 0.0, 0.0, 100.0, "Hz", "vertical-acceleration derivative low-pass filter; 0 = off"),
    P("PSC_ACCZ_SMAX", "FLOAT", 0.0, 0.0, 200.0, "", "vertical-acceleration output slew-rate limit; 0 = off"),
    P("PSC_JERK_Z", "FLOAT", 5.0, 0.5, 50.0, "m/s/s/s", "vertical jerk limit of the kinematic path"),
    P("PSC_POSXY_P", "FLOAT", 1.0, 0.0, 5.0, "1/s", "horizontal position P: velocity (m/s) per m of error"),
    P("PSC_VELXY_P", "FLOAT", 2.0, 0.0, 10.0, "1/s", "horizontal velocity P: acceleration per velocity error"),
    P("PSC_VELXY_I", "FLOAT", 1.0, 0.0, 5.0, "", "horizontal velocity I"),
    P("PSC_VELXY_D", "FLOAT", 0.25, 0.0, 2.0, "", "horizontal velocity D"),
    P("PSC_VELXY_IMAX", "FLOAT", 1000.0, 0.0, 4500.0, "cm/s/s", "horizontal velocity integrator limit"),
    P("PSC_VELXY_FLTE", "FLOAT", 5.0, 0.0, 100.0, "Hz", "horizontal velocity error low-pass filter"),
    P("PSC_VELXY_FLTD", "FLOAT", 5.0, 0.0, 100.0, "Hz", "horizontal velocity derivative low-pass filter"),
    P("PSC_VELXY_FF", "FLOAT", 0.0, 0.0, 6.0, "", "horizontal velocity feed-forward"),
    P("PSC_JERK_XY", "FLOAT", 5.0, 0.5, 50.0, "m/s/s/s", "horizontal jerk limit of the kinematic path"),
    P("PSC_ANGLE_MAX", "FLOAT", 0.0, 0.0, 45.0, "deg", "lean-angle limit of the position controller; 0 = ANGLE_MAX"),
)
