"""Where the parameter table departs from ArduCopter 4.5.7 SITL, each with its reason.

The reference is ``../shared/ardupilot-sitl/params-ArduCopter-4.5.7-sx1.parm``: every parameter
ArduCopter 4.5.7 SITL publishes after booting with ArduPilot's ``copter.parm`` (what
sim_vehicle.py loads). tests/test_params_conformance.py checks that every published name is in
that list with the same default (compared as C floats), except the rows below; it also fails
on a row that no longer matches a real difference. docs/params.md renders this table.

``pattern`` is an fnmatch pattern over parameter names; ``kind`` is "default" (the name is in
4.5.7, our default differs), "absent" (4.5.7 has no such name) or "live" (the list agrees, but a
running 4.5.7 SITL writes another value at boot; tests/test_ardupilot_conformance.py meets these).
"""

from __future__ import annotations

from fnmatch import fnmatchcase
from typing import NamedTuple

ARDUPILOT_457_PARAM_COUNT = 1390   # lines of params-ArduCopter-4.5.7-sx1.parm (the test re-counts)


class Difference(NamedTuple):
    pattern: str
    kind: str      # "default" | "absent" | "live"
    reason: str


_COPTER_PARM = "copter.parm (SITL's defaults file) sets it; quad_sitl keeps ArduCopter's firmware default"

DIFFERENCES: tuple[Difference, ...] = (
    # --- values that copter.parm, not the firmware, gives the 4.5.7 list ---------------------
    Difference("FLTMODE[1-5]", "default", _COPTER_PARM + " (0 = STABILIZE on every switch position)"),
    Difference("RC7_OPTION", "default", _COPTER_PARM + " (copter.parm puts SaveWaypoint on RC7)"),
    Difference("RC[1-8]_MIN", "default", _COPTER_PARM + " 1100 (copter.parm calibrates the SITL radio to 1000)"),
    Difference("RC[1-8]_MAX", "default", _COPTER_PARM + " 1900 (copter.parm calibrates the SITL radio to 2000)"),
    Difference("RC3_TRIM", "default",
               "1100: the value a radio calibration leaves on the throttle (stick at the bottom); the firmware "
               "default and copter.parm are 1500. The throttle is a range channel, so TRIM only enters the RC "
               "pre-arm check"),
    Difference("ATC_RAT_YAW_[PI]", "default", _COPTER_PARM + " (0.18 / 0.018)"),
    Difference("MOT_THST_HOVER", "default", _COPTER_PARM + " 0.35; it is learned in flight (MOT_HOVER_LEARN 2)"),
    Difference("MOT_BAT_VOLT_M[AI][XN]", "default",
               _COPTER_PARM + " 0 (battery compensation off); copter.parm sets 12.8 / 9.6 V"),
    Difference("FENCE_RADIUS", "default", _COPTER_PARM + " 300 m; copter.parm sets 150 m"),
    Difference("FRAME_TYPE", "default",
               "1 = X: the thesis F450 is an X frame; copter.parm sets 0 (plus) for SITL's built-in plus model"),
    Difference("INS_GYROFFS_[XYZ]", "default",
               "the 4.5.7 list holds what SITL's boot gyro calibration measured (~3e-5 rad/s); the default is 0"),
    Difference("COMPASS_OFS_[XYZ]", "default",
               _COPTER_PARM + " 0; copter.parm sets 5, 13, -18 mGauss to cancel SITL's simulated hard-iron "
               "offset SIM_MAG1_OFS, and quad_sitl's simulated compass has none"),
    # --- quad_sitl's own choices -------------------------------------------------------------
    Difference("LOG_BITMASK", "default",
               "442367 = ArduCopter's 180222 + ATTITUDE_FAST + IMU_FAST, so logs carry 400 Hz IMU/ATT/RATE "
               "for model identification (the 4.5.7 list: 176126)"),
    Difference("AHRS_RP_P", "default",
               "0.3: the gain of quad_sitl's complementary filter toward the accelerometer (ArduPilot's 0.2 "
               "is DCM's, which ArduCopter only falls back to)"),
    Difference("PSC_VELXY_D", "default",
               "0.25 against 4.5.7's 0.5 (not set by copter.parm): not reconciled yet, owned by the "
               "horizontal position controller (fc/pos_xy.py)"),
    Difference("SIM_ACC1_RND", "default", "sensor noise on by default (ArduPilot SITL: 0, noiseless)"),
    Difference("SIM_GYR1_RND", "default", "sensor noise on by default (ArduPilot SITL: 0, noiseless)"),
    Difference("SIM_BARO_RND", "default", "sensor noise on by default (copter.parm sets 0)"),
    Difference("SIM_GPS_NOISE", "default", "a slowly wandering GPS error by default (ArduPilot SITL: 0)"),
    Difference("TERRAIN_ENABLE", "default",
               "0: no terrain database is kept (4.5.7: 1, asking the ground station for grid blocks with "
               "TERRAIN_REQUEST); TERRAIN_CHECK is answered with 'no terrain'"),
    # --- values a running 4.5.7 SITL writes at boot (the list file was taken before) ------------
    Difference("COMPASS_DEC", "live", "4.5.7 computes it from the position (COMPASS_AUTODEC 1) once GPS has a fix; "
               "quad_sitl's estimator takes the simulated field's own direction and leaves it 0"),
    Difference("BATT_CAPACITY", "live", "4.5.7 SITL copies the frame model's battery (2600 mAh for thesis_f450.json); "
               "quad_sitl keeps ArduCopter's 3300 and simulates the pack from the vehicle file"),
    Difference("SIM_SPEEDUP", "live", "4.5.7 SITL writes its --speedup into it; quad-sitl run's --speedup wins at start without writing it (a PARAM_SET paces at once)"),
    Difference("SIM_BATT_CAP_AH", "live", "4.5.7 SITL writes the frame model's battery capacity into it"),
    # --- names 4.5.7 does not have -------------------------------------------------------------
    Difference("INAV_TC_[XZ]*", "absent",
               "Copter 3.x names (AP_InertialNav) kept for the complementary filter's time constants; 4.x "
               "has the EKF instead"),
    Difference("ATC_LAND_[RPY]_MULT", "absent",
               "landed-gain multipliers of newer ArduCopter (AC_AttitudeControl on master); not in 4.5.7"),
)


def difference_for(name: str, *kinds: str) -> Difference | None:
    """The first row of one of those kinds whose pattern matches the name."""
    for d in DIFFERENCES:
        if d.kind in kinds and fnmatchcase(name, d.pattern):
            return d
    return None
