"""ArduCopter 3.2/3.3 parameter names and units -> 4.x, the way ArduPilot upgrades them.

Source: ArduCopter ``Copter::convert_pid_parameters()`` (added for Copter 3.4, commit
a9cda8b384, Feb 2016) plus the later renames it chains into (FILT -> FLTD/FLTT/FLTE in
4.0, ACRO_*_P -> ACRO_*_RATE in 4.2, FS_BATT_* -> BATT_* in 3.6, FRAME -> FRAME_TYPE in 3.5).

Rate-PID gains: ArduPilot multiplies by 1.27 (centidegrees -> radians and +-4500 -> +-1
motor input), but on X, V and H frames the factor is 0.9 *instead of* 1.27
(``pid_scaler = 0.9f`` replaces it: 1.27 x cos 45 deg, since +-1 now gives full rotation on
the diagonal motors). So thesis roll P 0.164 on an X quad becomes 0.1476, not 0.187.
"""

from __future__ import annotations

import struct

PID_SCALE = 1.27      # plus (and other non-X) frames
PID_SCALE_X = 0.9     # X, V, H frames: replaces PID_SCALE
IMAX_SCALE = 1.0 / 4500.0
THROTTLE_SCALE = 0.001  # 0..1000 PWM-ish throttle -> 0..1
ACRO_SCALE = 45.0     # ACRO_RP_P (rate per stick unit) -> deg/s at full stick
X_FRAME_TYPES = (1, 2, 3)  # FRAME_TYPE X, V, H


# legacy name -> ((new name, factor kind), ...); kinds are resolved in _factor()
_MAP: dict[str, tuple[tuple[str, str], ...]] = {}
for _ax in ("RLL", "PIT", "YAW"):  # same axis abbreviations in 3.2 and 4.x
    for _term in ("P", "I", "D"):
        _MAP[f"RATE_{_ax}_{_term}"] = ((f"ATC_RAT_{_ax}_{_term}", "pid"),)
    _MAP[f"RATE_{_ax}_IMAX"] = ((f"ATC_RAT_{_ax}_IMAX", "imax"),)
    _MAP[f"STB_{_ax}_P"] = ((f"ATC_ANG_{_ax}_P", "same"),)
# RATE_*_FILT_HZ is a Copter 3.3 name (3.2 had a fixed 20 Hz D filter); multicopters
# moved roll/pitch FILT to FLTD and FLTT, yaw FILT to FLTE in Copter 4.0.
_MAP["RATE_RLL_FILT_HZ"] = (("ATC_RAT_RLL_FLTD", "same"), ("ATC_RAT_RLL_FLTT", "same"))
_MAP["RATE_PIT_FILT_HZ"] = (("ATC_RAT_PIT_FLTD", "same"), ("ATC_RAT_PIT_FLTT", "same"))
_MAP["RATE_YAW_FILT_HZ"] = (("ATC_RAT_YAW_FLTE", "same"),)
_MAP.update({
    "THR_MIN": (("MOT_SPIN_MIN", "throttle"),),
    "THR_MID": (("MOT_THST_HOVER", "throttle"),),
    "POS_Z_P": (("PSC_POSZ_P", "same"),),
    "VEL_Z_P": (("PSC_VELZ_P", "same"),),
    "ACCEL_Z_P": (("PSC_ACCZ_P", "same"),),
    "ACCEL_Z_I": (("PSC_ACCZ_I", "same"),),
    "ACCEL_Z_D": (("PSC_ACCZ_D", "same"),),
    "ACCEL_Z_IMAX": (("PSC_ACCZ_IMAX", "same"),),
    "ACCEL_Z_FILT_HZ": (("PSC_ACCZ_FLTE", "same"),),
    "POS_XY_P": (("PSC_POSXY_P", "same"),),
    "VEL_XY_P": (("PSC_VELXY_P", "same"),),
    "VEL_XY_I": (("PSC_VELXY_I", "same"),),
    "VEL_XY_IMAX": (("PSC_VELXY_IMAX", "same"),),
    "WPNAV_LOIT_SPEED": (("LOIT_SPEED", "same"),),
    "WPNAV_LOIT_JERK": (("LOIT_BRK_JERK", "same"),),
    "WPNAV_LOIT_MAXA": (("LOIT_ACC_MAX", "same"),),
    "WPNAV_LOIT_MINA": (("LOIT_BRK_ACCEL", "same"),),
    "ACRO_RP_P": (("ACRO_RP_RATE", "acro"),),
    "ACRO_YAW_P": (("ACRO_Y_RATE", "acro"),),
    "RC_FEEL_RP": (("ATC_INPUT_TC", "feel"),),
    "FRAME": (("FRAME_TYPE", "same"),),
    "FS_BATT_VOLTAGE": (("BATT_LOW_VOLT", "same"),),
    "FS_BATT_MAH": (("BATT_LOW_MAH", "same"),),
    "FS_BATT_ENABLE": (("BATT_FS_LOW_ACT", "same"),),  # 0 off, 1 land, 2 RTL in both
})

LEGACY_NAMES = frozenset(_MAP)

# Copter 3.2 parameters that ArduPilot dropped without a conversion (loading them warns).
DROPPED = {
    "THR_MAX": "4.x always allows full throttle (MOT_SPIN_MAX sets the top)",
    "MOT_SPIN_ARMED": "PWM above minimum; set MOT_SPIN_ARM (fraction) by hand",
    "MOT_TCRV_ENABLE": "thrust curve replaced by MOT_THST_EXPO",
    "MOT_TCRV_MIDPCT": "thrust curve replaced by MOT_THST_EXPO",
    "MOT_TCRV_MAXPCT": "thrust curve replaced by MOT_SPIN_MAX",
    "ATC_RATE_RP_MAX": "replaced by ATC_RATE_R_MAX / ATC_RATE_P_MAX (deg/s)",
    "ATC_ACCEL_RP_MAX": "replaced by ATC_ACCEL_R_MAX / ATC_ACCEL_P_MAX",
}

# Thesis Table 3.2 ("PID values", best tuning of the F450 X quad on ArduCopter 3.2).
# The thesis text (section 5) once quotes pitch D as 0.005; the table says 0.0045.
THESIS_TABLE_3_2 = {
    "RATE_RLL_P": 0.164, "RATE_RLL_I": 0.05, "RATE_RLL_D": 0.004,
    "RATE_PIT_P": 0.164, "RATE_PIT_I": 0.085, "RATE_PIT_D": 0.0045,
    "RATE_YAW_P": 0.2, "RATE_YAW_I": 0.002, "RATE_YAW_D": 0.0,
}


def _float32_short(x: float) -> float:
    """The shortest decimal that is the same C float: 0.164 * 0.9 -> 0.1476, as ArduPilot stores it."""
    f32 = struct.unpack("<f", struct.pack("<f", x))[0]
    for digits in range(1, 10):
        y = float(f"{x:.{digits}g}")
        if struct.unpack("<f", struct.pack("<f", y))[0] == f32:
            return y
    return f32


def _factor(kind: str, value: float, frame_x: bool) -> float:
    if kind == "pid":
        return value * (PID_SCALE_X if frame_x else PID_SCALE)
    if kind == "imax":
        return value * IMAX_SCALE
    if kind == "throttle":
        return value * THROTTLE_SCALE
    if kind == "acro":
        return value * ACRO_SCALE
    if kind == "feel":  # ArduPilot: ATC_INPUT_TC = 1 / (2 + RC_FEEL_RP / 10)
        return 1.0 / (2.0 + value * 0.1)
    return value


def convert_legacy(name: str, value: float, frame_x: bool = True) -> list[tuple[str, float]]:
    """Modern (name, value) pairs for one Copter 3.2/3.3 parameter; [] if the name is not legacy."""
    return [(new, _float32_short(_factor(kind, float(value), frame_x))) for new, kind in _MAP.get(name.upper(), ())]


def is_x_frame(frame_type: float) -> bool:
    """True for the frame types ArduPilot's conversion treats as X (X, V, H)."""
    return int(frame_type) in X_FRAME_TYPES


def convert_table(legacy: dict[str, float], frame_x: bool = True) -> dict[str, float]:
    """Convert a whole {legacy name: value} mapping (unknown names are skipped)."""
    out: dict[str, float] = {}
    for name, value in legacy.items():
        out.update(convert_legacy(name, value, frame_x))
    return out
