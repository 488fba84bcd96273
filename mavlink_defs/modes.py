"""ArduCopter flight modes, declared as data (ArduCopter/mode.h ``enum class Number``).

``MODES`` maps the HEARTBEAT ``custom_mode`` number to the name ArduPilot and pymavlink use
(``mavutil.mode_mapping_acm``). Which of them the emulator flies is decided by the
``quad_sitl.fc.modes`` package at runtime (``quad_sitl.fc.modes.IMPLEMENTED``), not here.

``MODE_REASONS`` are the ModeReason values recorded in the MODE log message (Rsn field,
AP_Vehicle/ModeReason.h), keyed by the short reason strings the flight controller uses.
"""

from __future__ import annotations

STABILIZE = 0
ACRO = 1
ALT_HOLD = 2
AUTO = 3
GUIDED = 4
LOITER = 5
RTL = 6
CIRCLE = 7
LAND = 9
DRIFT = 11
SPORT = 13
FLIP = 14
AUTOTUNE = 15
POSHOLD = 16
BRAKE = 17
THROW = 18
AVOID_ADSB = 19
GUIDED_NOGPS = 20
SMART_RTL = 21
FLOWHOLD = 22
FOLLOW = 23
ZIGZAG = 24
SYSTEMID = 25
AUTOROTATE = 26   # helicopters only
AUTO_RTL = 27
TURTLE = 28

MODES: dict[int, str] = {
    STABILIZE: "STABILIZE",
    ACRO: "ACRO",
    ALT_HOLD: "ALT_HOLD",
    AUTO: "AUTO",
    GUIDED: "GUIDED",
    LOITER: "LOITER",
    RTL: "RTL",
    CIRCLE: "CIRCLE",
    LAND: "LAND",
    DRIFT: "DRIFT",
    SPORT: "SPORT",
    FLIP: "FLIP",
    AUTOTUNE: "AUTOTUNE",
    POSHOLD: "POSHOLD",
    BRAKE: "BRAKE",
    THROW: "THROW",
    AVOID_ADSB: "AVOID_ADSB",
    GUIDED_NOGPS: "GUIDED_NOGPS",
    SMART_RTL: "SMART_RTL",
    FLOWHOLD: "FLOWHOLD",
    FOLLOW: "FOLLOW",
    ZIGZAG: "ZIGZAG",
    SYSTEMID: "SYSTEMID",
    AUTOROTATE: "AUTOROTATE",
    AUTO_RTL: "AUTO_RTL",
    TURTLE: "TURTLE",
}

BY_NAME: dict[str, int] = {name: num for num, name in MODES.items()}

# Numbers the ArduCopter 4.5.7 SITL build does not have (its MODE_SPORT_ENABLED and the
# helicopter-only AUTOROTATE are off): it answers "No such mode 13", as for any unknown number.
# (Checked on the binary: every number 0..28 set while disarmed.)
NOT_BUILT: frozenset[int] = frozenset((SPORT, AUTOROTATE))

# Short text names ArduPilot prints in "Mode change to X failed" and the MODE log (mode.h name4()).
NAME4: dict[int, str] = {
    STABILIZE: "STAB", ACRO: "ACRO", ALT_HOLD: "ALT", AUTO: "AUTO", GUIDED: "GUID", LOITER: "LOIT",
    RTL: "RTL", CIRCLE: "CIRC", LAND: "LAND", DRIFT: "DRIF", SPORT: "SPRT", FLIP: "FLIP",
    AUTOTUNE: "ATUN", POSHOLD: "PHLD", BRAKE: "BRAK", THROW: "THRW", AVOID_ADSB: "AVOI",
    GUIDED_NOGPS: "GNGP", SMART_RTL: "SRTL", FLOWHOLD: "FHLD", FOLLOW: "FOLL", ZIGZAG: "ZIGZ",
    SYSTEMID: "SYSI", AUTOROTATE: "AROT", AUTO_RTL: "ARTL", TURTLE: "TRTL",
}

# ModeReason (MODE.Rsn). Keys are the reason strings passed to FlightController.set_mode.
MODE_REASONS: dict[str, int] = {
    "unknown": 0,
    "rc": 1,                 # RC_COMMAND: flight-mode switch
    "gcs": 2,                # GCS_COMMAND
    "radio_failsafe": 3,
    "battery_failsafe": 4,
    "gcs_failsafe": 5,
    "ekf_failsafe": 6,
    "mission_end": 8,
    "throttle_land_escape": 9,
    "fence_breach": 10,      # FENCE_BREACHED
    "brake_timeout": 12,
    "flip_complete": 13,
    "crash_failsafe": 19,
    "scenario": 2,           # a scenario acts as a ground station
    "initialised": 26,       # INITIALISED: the mode at boot
}
