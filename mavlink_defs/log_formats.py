"""ArduPilot DataFlash (.bin) log formats, declared as data.

Layouts follow ArduPilot 4.x (`libraries/AP_Logger/LogStructure.h` and the
per-library `LogStructure.h` files; see /work/shared/reference/ardupilot.md
section 4). A record on disk is ``0xA3 0x95 <msg_id> <packed little-endian
payload>``; the payload layout is given by the format characters below.

Scaling convention (what `quad_sitl.logs.dataflash` implements): callers pass
physical values; fields of format char c/C/e/E are stored as round(value*100)
and L as round(value*1e7), which is exactly what pymavlink undoes on read.
Every other field is stored as passed, in the unit given by its UNIT/MULT
chars (e.g. CTUN.CRt is an int16 in cm/s: unit 'n' m/s, multiplier 'B' 1e-2).

Message IDs: FMT=128 and PARM=32 are ArduPilot's fixed values, CTUN=0 is
ArduCopter's; ArduPilot numbers the rest per build, so readers key on FMT and
we simply pick free unique IDs below 128.
"""

from __future__ import annotations

import enum
import struct
from typing import Iterable, NamedTuple

HEAD_BYTE1 = 0xA3
HEAD_BYTE2 = 0x95
HEADER_LEN = 3
MAX_RECORD_LEN = 255      # FMT.Length is a uint8 and counts the header
MAX_NAME_LEN = 4          # FMT.Name is char[4]
MAX_FORMAT_LEN = 16       # FMT.Format and FMTU.UnitIds/MultIds are char[16]
MAX_LABELS_LEN = 64       # FMT.Columns is char[64]

# format char -> (struct code, C type)  (LogStructure.h header comment;
# 'g' float16 is not written by ArduPilot 4.x but pymavlink reads it)
FORMAT_CHARS: dict[str, tuple[str, str]] = {
    "a": ("64s", "int16_t[32]"),
    "b": ("b", "int8_t"),
    "B": ("B", "uint8_t"),
    "h": ("h", "int16_t"),
    "H": ("H", "uint16_t"),
    "i": ("i", "int32_t"),
    "I": ("I", "uint32_t"),
    "f": ("f", "float"),
    "d": ("d", "double"),
    "g": ("e", "float16"),
    "n": ("4s", "char[4]"),
    "N": ("16s", "char[16]"),
    "Z": ("64s", "char[64]"),
    "c": ("h", "int16_t * 100"),
    "C": ("H", "uint16_t * 100"),
    "e": ("i", "int32_t * 100"),
    "E": ("I", "uint32_t * 100"),
    "L": ("i", "int32_t latitude/longitude * 1e7"),
    "M": ("B", "uint8_t flight mode"),
    "q": ("q", "int64_t"),
    "Q": ("Q", "uint64_t"),
}

# format chars whose stored integer is the physical value times this factor
FORMAT_SCALE: dict[str, float] = {"c": 100.0, "C": 100.0, "e": 100.0, "E": 100.0, "L": 1e7}
STRING_CHARS = "nNZ"
INT_CHARS = "bBhHiIqQM"       # plain integers: stored as passed
FLOAT_CHARS = "fdg"

# UNIT: char -> unit string (LogStructure.h log_Units; mid-2025 master list)
UNITS: dict[str, str] = {
    "-": "",              # no unit (pure number, or a string)
    "?": "UNKNOWN",
    "A": "A",
    "a": "Ah",
    "d": "deg",
    "b": "B",
    "B": "B/s",
    "k": "deg/s",
    "D": "deglatitude",
    "e": "deg/s/s",
    "E": "rad/s",
    "G": "Gauss",
    "h": "degheading",
    "i": "A.s",
    "J": "W.s",
    "l": "l",
    "L": "rad/s/s",
    "m": "m",
    "n": "m/s",
    "o": "m/s/s",
    "O": "degC",
    "%": "%",
    "S": "satellites",
    "s": "s",
    "t": "N.m",
    "q": "rpm",
    "r": "rad",
    "U": "deglongitude",
    "u": "ppm",
    "v": "V",
    "P": "Pa",
    "w": "Ohm",
    "W": "Watt",
    "X": "W.h",
    "y": "l/s",
    "Y": "us",
    "z": "Hz",
    "#": "instance",      # marks the instance field (pymavlink: MSG[instance])
}

# MULT: char -> multiplier applied to the *raw stored* value
MULTS: dict[str, float] = {
    "-": 0.0,     # no multiplier (e.g. a string)
    "?": 1.0,     # not worked out yet
    "2": 1e2,
    "1": 1e1,
    "0": 1e0,
    "A": 1e-1,
    "B": 1e-2,
    "C": 1e-3,
    "D": 1e-4,
    "E": 1e-5,
    "F": 1e-6,
    "G": 1e-7,
    "I": 1e-9,
    "!": 3.6,     # A.s -> mAh, km/h -> m/s
    "/": 3600.0,  # A.s -> Ah
}


class LogFormat(NamedTuple):
    """One message type: the FMT record plus its FMTU units/multipliers."""
    name: str       # <= 4 chars
    msg_id: int     # 0..255, unique in a log
    fmt: str        # format chars, one per field
    labels: str     # comma-separated field names
    units: str      # one UNIT char per field
    mults: str      # one MULT char per field
    doc: str


class LogEvent(enum.IntEnum):
    """EV.Id values (AP_Logger.h LogEvent)."""
    ARMED = 10
    DISARMED = 11
    AUTO_ARMED = 15
    LAND_COMPLETE_MAYBE = 17
    LAND_COMPLETE = 18
    LOST_GPS = 19
    SET_HOME = 25
    NOT_LANDED = 28


class LogErrorSubsystem(enum.IntEnum):
    """ERR.Subsys values (AP_Logger.h LogErrorSubsystem, subset)."""
    MAIN = 1
    RADIO = 2
    COMPASS = 3
    FAILSAFE_RADIO = 5
    FAILSAFE_BATT = 6
    FAILSAFE_GCS = 8
    FAILSAFE_FENCE = 9
    FLIGHT_MODE = 10
    GPS = 11
    CRASH_CHECK = 12
    EKFCHECK = 16
    FAILSAFE_EKFINAV = 17
    NAVIGATION = 22
    FAILSAFE_VIBE = 29


_PID_LABELS = "TimeUS,Tar,Act,Err,P,I,D,FF,DFF,Dmod,SRate,Flags"
_RC_LABELS = "TimeUS," + ",".join(f"C{i}" for i in range(1, 15))


def _pid(name: str, msg_id: int, axis: str) -> LogFormat:
    return LogFormat(name, msg_id, "QffffffffffB", _PID_LABELS, "s-----------", "F-----------",
                     f"{axis} PID: target, actual, error, P/I/D/FF/DFF terms, Dmod, slew rate, limit flags")


FMT = LogFormat("FMT", 128, "BBnNZ", "Type,Length,Name,Format,Columns", "-b---", "-----",
                "Defines a message type: id, total record length, name, format chars, labels")
UNIT = LogFormat("UNIT", 49, "QbZ", "TimeUS,Id,Label", "s--", "F--",
                 "Maps a unit char referenced by FMTU to its unit string")
MULT = LogFormat("MULT", 50, "Qbd", "TimeUS,Id,Mult", "s--", "F--",
                 "Maps a multiplier char referenced by FMTU to its numeric multiplier")
FMTU = LogFormat("FMTU", 48, "QBNN", "TimeUS,FmtType,UnitIds,MultIds", "s---", "F---",
                 "Unit and multiplier chars for every field of message type FmtType")
PARM = LogFormat("PARM", 32, "QNff", "TimeUS,Name,Value,Default", "s---", "F---",
                 "Parameter value and its default")
MSG = LogFormat("MSG", 34, "QZ", "TimeUS,Message", "s-", "F-",
                "Text message (firmware banner, STATUSTEXT copies)")
MODE = LogFormat("MODE", 51, "QMBB", "TimeUS,Mode,ModeNum,Rsn", "s---", "F---",
                 "Flight mode change: copter mode number (twice) and ModeReason")
EV = LogFormat("EV", 54, "QB", "TimeUS,Id", "s-", "F-",
               "Event (LogEvent id: armed, disarmed, land complete, ...)")
ERR = LogFormat("ERR", 55, "QBB", "TimeUS,Subsys,ECode", "s--", "F--",
                "Error/failsafe: subsystem and subsystem-specific code")
ARM = LogFormat("ARM", 56, "QBIBB", "TimeUS,ArmState,ArmChecks,Forced,Method", "s----", "F----",
                "Arming state change with arming-check mask, forced flag and method")
VER = LogFormat("VER", 57, "QBHBBBBIZHBBII", "TimeUS,BT,BST,Maj,Min,Pat,FWT,GH,FWS,APJ,BU,FV,IMI,ICI",
                "s-------------", "F-------------",
                "Firmware version: board type/subtype, version, fw type, git hash, fw string, build")
ATT = LogFormat("ATT", 38, "QffffffB", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,AEKF",
                "sddddhh-", "F000000-",
                "Attitude: desired and achieved roll/pitch/yaw (deg), active EKF type")
RATE = LogFormat("RATE", 40, "Qfffffffffffff",
                 "TimeUS,RDes,R,ROut,PDes,P,POut,YDes,Y,YOut,ADes,A,AOut,AOutSlew",
                 "skk-kk-kk-oo--", "F?????????BB--",
                 "Rate loop: desired/actual body rates (deg/s), outputs (-1..1); ADes/A in cm/s/s")
IMU = LogFormat("IMU", 52, "QBffffffIIfBBHH",
                "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz",
                "s#EEEooo--O--zz", "F-000000-----00",
                "IMU: gyro (rad/s), accel (m/s/s), error counts, temperature, health, rates")
BARO = LogFormat("BARO", 37, "QBfffcfIffBf",
                 "TimeUS,I,Alt,AltAMSL,Press,Temp,CRt,SMS,Offset,GndTemp,H,CPress",
                 "s#mmPOnsmO-P", "F-000B0C?0-0",
                 "Barometer: altitude, AMSL altitude, pressure, temperature, climb rate, sample ms")
GPS = LogFormat("GPS", 42, "QBBIHBcLLeffffB",
                "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U",
                "s#-s-S-DUmnhnh-", "F--C-0BGGB000--",
                "GPS fix: status, week/ms, sats, HDop, lat/lon (deg), alt (m), speed, course, VZ")
BAT = LogFormat("BAT", 41, "QBfffffcfBBB",
                "TimeUS,Inst,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res,RemPct,H,SH",
                "s#vvAaXOw%-%", "F-000C0?0000",
                "Battery: volts, resting volts, amps, used mAh, used Wh, temp, resistance, % left")
RCIN = LogFormat("RCIN", 35, "QHHHHHHHHHHHHHH", _RC_LABELS, "s" + "Y" * 14, "F" + "-" * 14,
                 "RC input channels 1-14 (us)")
RCOU = LogFormat("RCOU", 36, "QHHHHHHHHHHHHHH", _RC_LABELS, "s" + "Y" * 14, "F" + "-" * 14,
                 "Servo/motor output channels 1-14 (us)")
CTUN = LogFormat("CTUN", 0, "Qffffffefffhh",
                 "TimeUS,ThI,ABst,ThO,ThH,DAlt,Alt,BAlt,DSAlt,SAlt,TAlt,DCRt,CRt",
                 "s----mmmmmmnn", "F----00B000BB",
                 "Copter throttle/altitude control; DCRt/CRt are int16 cm/s as in ArduCopter")
PIDR = _pid("PIDR", 43, "Roll rate")
PIDP = _pid("PIDP", 44, "Pitch rate")
PIDY = _pid("PIDY", 45, "Yaw rate")
PIDA = _pid("PIDA", 46, "Vertical acceleration")
MOTB = LogFormat("MOTB", 58, "QfffffB", "TimeUS,LiftMax,BatVolt,ThLimit,ThrAvMx,ThrOut,FailFlags",
                 "s------", "F------",
                 "Motor/battery: lift compensation, volt ratio, throttle limit/avg max/out, fail flags")
XKF1 = LogFormat("XKF1", 33, "QBccCfffffffccce",
                 "TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH",
                 "s#ddhnnnnmmmkkkm", "F-BBB0000000BBBB",
                 "EKF3 outputs: attitude (deg), NED velocity/position, gyro bias (deg/s), origin hgt")
VIBE = LogFormat("VIBE", 53, "QBfffI", "TimeUS,IMU,VibeX,VibeY,VibeZ,Clip", "s#ooo-", "F-000-",
                 "Vibration levels (m/s/s) and accelerometer clipping count")
MAG = LogFormat("MAG", 47, "QBhhhhhhhhhBI", "TimeUS,I,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOX,MOY,MOZ,Health,S",
                "s#GGGGGGGGG-s", "F-CCCCCCCCC-F",
                "Compass: field, offsets and motor offsets as int16 milligauss, health, sample us")
SIM = LogFormat("SIM", 39, "QccCfLLffff", "TimeUS,Roll,Pitch,Yaw,Alt,Lat,Lng,Q1,Q2,Q3,Q4",
                "sddhmDU????", "FBBB0GG????",
                "SITL truth: attitude (deg), altitude AMSL (m), lat/lon (deg), attitude quaternion")
SIM2 = LogFormat("SIM2", 59, "Qdddffff", "TimeUS,PN,PE,PD,VN,VE,VD,As", "smmmnnnn", "F0000000",
                 "SITL truth: NED position from home (m), NED velocity (m/s), airspeed")
CMD = LogFormat("CMD", 61, "QHHHffffLLfB", "TimeUS,CTot,CNum,CId,Prm1,Prm2,Prm3,Prm4,Lat,Lng,Alt,Frame",
                "s-------DUm-", "F-------GG0-",
                "Mission command started (AP_Mission): count, index, MAV_CMD id, params, location, frame")
CAM = LogFormat("CAM", 62, "QBHIHLLeeefff", "TimeUS,I,Img,GPSTime,GPSWeek,Lat,Lng,Alt,RelAlt,GPSAlt,R,P,Y",
                "s#---DUmmmddd", "F----GGBBB000",
                "Camera shot (AP_Camera): image number, GPS time, location, AMSL/relative/GPS altitude, attitude")
SIMX = LogFormat("SIMX", 60, "Qffff", "TimeUS,O1,O2,O3,O4", "sEEEE", "F0000",
                 "Emulator-only (not ArduPilot): true rotor speeds of motors 1-4 (rad/s)")

# Order = order of FMT records at log start (FMT first, as ArduPilot does).
ALL_FORMATS: tuple[LogFormat, ...] = (
    FMT, UNIT, FMTU, MULT, PARM, MSG, MODE, EV, ERR, ARM, VER,
    ATT, RATE, IMU, BARO, GPS, BAT, RCIN, RCOU, CTUN, PIDR, PIDP, PIDY, PIDA,
    MOTB, XKF1, VIBE, MAG, SIM, SIM2, SIMX, CMD, CAM,
)
FORMATS_BY_NAME: dict[str, LogFormat] = {f.name: f for f in ALL_FORMATS}


def record_length(fmt: str) -> int:
    """Total record length in bytes (header included) for a format string."""
    return HEADER_LEN + struct.calcsize("<" + "".join(FORMAT_CHARS[c][0] for c in fmt))


def format_problems(formats: Iterable[LogFormat] = ALL_FORMATS) -> list[str]:
    """Every way `formats` breaks the DataFlash rules; empty list when valid."""
    problems: list[str] = []
    seen_ids: dict[int, str] = {}
    seen_names: set[str] = set()
    for f in formats:
        where = f"{f.name or '?'}({f.msg_id})"
        if not f.name or len(f.name) > MAX_NAME_LEN or not f.name.isascii():
            problems.append(f"{where}: name must be 1..{MAX_NAME_LEN} ASCII chars")
        if f.name in seen_names:
            problems.append(f"{where}: duplicate name")
        seen_names.add(f.name)
        if not 0 <= f.msg_id <= 255:
            problems.append(f"{where}: msg_id out of 0..255")
        elif f.msg_id in seen_ids:
            problems.append(f"{where}: msg_id already used by {seen_ids[f.msg_id]}")
        seen_ids.setdefault(f.msg_id, f.name)
        labels = f.labels.split(",")
        if not (len(f.fmt) == len(labels) == len(f.units) == len(f.mults)):
            problems.append(f"{where}: lengths differ: fmt {len(f.fmt)}, labels {len(labels)}, "
                            f"units {len(f.units)}, mults {len(f.mults)}")
        if len(f.fmt) > MAX_FORMAT_LEN:
            problems.append(f"{where}: more than {MAX_FORMAT_LEN} fields")
        if len(f.labels) > MAX_LABELS_LEN:
            problems.append(f"{where}: labels longer than {MAX_LABELS_LEN} chars")
        if any(not lab for lab in labels) or len(set(labels)) != len(labels):
            problems.append(f"{where}: empty or repeated label")
        bad = sorted(set(f.fmt) - FORMAT_CHARS.keys())
        if bad:
            problems.append(f"{where}: unknown format chars {bad}")
        elif record_length(f.fmt) > MAX_RECORD_LEN:
            problems.append(f"{where}: record length {record_length(f.fmt)} > {MAX_RECORD_LEN}")
        if set(f.units) - UNITS.keys():
            problems.append(f"{where}: unknown unit chars {sorted(set(f.units) - UNITS.keys())}")
        if set(f.mults) - MULTS.keys():
            problems.append(f"{where}: unknown mult chars {sorted(set(f.mults) - MULTS.keys())}")
        if not f.doc or "\n" in f.doc:
            problems.append(f"{where}: doc must be one line")
    if FMT.name in seen_names and seen_ids.get(128) != FMT.name:
        problems.append("FMT must have msg_id 128")
    return problems


def validate_formats(formats: Iterable[LogFormat] = ALL_FORMATS) -> None:
    """Raise ValueError listing every problem in `formats`."""
    problems = format_problems(formats)
    if problems:
        raise ValueError("invalid log formats:\n  " + "\n  ".join(problems))
