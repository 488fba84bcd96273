"""The scenario file schema, declared once: key, type, allowed range, default, doc.

``check(table, keys, path, source)`` validates one TOML table against a tuple of Keys:
unknown keys, missing required keys, wrong types and out-of-range values raise an
InputError that names the scenario file, the key path (``timeline[3].signal.amplitude``,
indices from 0), the value and what is allowed. The README's key reference is generated
from these tables (``reference_markdown()``).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from quad_sitl.errors import InputError
from quad_sitl.scenario.signals import KINDS as SIGNAL_KINDS

REQUIRED = object()  # default marker: the key must be given


class Key(NamedTuple):
    name: str
    type: str            # number | int | bool | str | mode | table | list | int_list
    lo: float | None = None
    hi: float | None = None
    default: Any = None  # REQUIRED, or the value used when the key is left out
    doc: str = ""
    choices: tuple = ()


_TYPE_WORDS = {"number": "a number", "int": "a whole number", "bool": "true or false",
               "str": "a string", "mode": "a flight mode name or number", "table": "a table",
               "list": "an array of tables", "int_list": "an array of whole numbers"}


def _type_ok(value: Any, typ: str) -> bool:
    if typ == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if typ == "int":
        return isinstance(value, int) and not isinstance(value, bool)
    if typ == "bool":
        return isinstance(value, bool)
    if typ == "str":
        return isinstance(value, str)
    if typ == "mode":
        return isinstance(value, str) or (isinstance(value, int) and not isinstance(value, bool))
    if typ == "table":
        return isinstance(value, dict)
    if typ == "list":
        return isinstance(value, list) and all(isinstance(v, dict) for v in value)
    if typ == "int_list":
        return isinstance(value, list) and all(isinstance(v, int) and not isinstance(v, bool)
                                               for v in value)
    raise ValueError(typ)


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def expected_text(key: Key) -> str:
    if key.choices:
        return "one of " + ", ".join(repr(c) for c in key.choices)
    words = _TYPE_WORDS[key.type]
    if key.lo is not None and key.hi is not None:
        items = "with items " if key.type == "int_list" else ""
        return f"{words} {items}in [{_num(key.lo)}, {_num(key.hi)}]"
    if key.lo is not None:
        return f"{words} >= {_num(key.lo)}"
    return words


def check_value(value: Any, key: Key, path: str, source: str) -> Any:
    if not _type_ok(value, key.type):
        raise InputError(source, path, value, expected_text(key))
    if key.choices and value not in key.choices:
        raise InputError(source, path, value, expected_text(key))
    items = value if key.type == "int_list" else [value] if key.type in ("number", "int") else []
    for v in items:
        if not math.isfinite(v) or (key.lo is not None and v < key.lo) or (
                key.hi is not None and v > key.hi):
            raise InputError(source, path, value, expected_text(key))
    if key.type == "number":
        return float(value)
    return value


def check(table: Any, keys: tuple[Key, ...], path: str, source: str) -> dict:
    """Validate ``table``; return a new dict with every key, defaults filled in."""
    if not isinstance(table, dict):
        raise InputError(source, path or "(top level)", table, "a table")
    by_name = {k.name: k for k in keys}
    for name, value in table.items():
        if name not in by_name:
            raise InputError(source, join(path, name), value,
                             "one of the keys " + ", ".join(by_name) if by_name else "no keys here")
    out = {}
    for key in keys:
        where = join(path, key.name)
        if key.name in table:
            out[key.name] = check_value(table[key.name], key, where, source)
        elif key.default is REQUIRED:
            raise InputError(source, where, None, expected_text(key) + " (missing)")
        else:
            out[key.name] = key.default
    return out


def join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def exactly_one(table: dict, names: tuple[str, ...], path: str, source: str) -> str:
    given = [n for n in names if table.get(n) is not None]
    if len(given) != 1:
        raise InputError(source, path, {n: table[n] for n in given} or None,
                         "exactly one of " + ", ".join(names))
    return given[0]


# --- the tables ---------------------------------------------------------------------
MAX_DURATION_S = 7200.0
PWM = (800.0, 2200.0)

TOP_LEVEL = (
    Key("name", "str", doc="scenario name (default: the file name)"),
    Key("description", "str", default="", doc="free text"),
    Key("duration_s", "number", 0.01, MAX_DURATION_S, REQUIRED,
        "maximum sim time; the run also ends once the timeline is done and the vehicle is disarmed"),
    Key("seed", "int", 0, 2**31 - 1, 0, "random seed (sensor noise, turbulence); --seed overrides"),
    Key("vehicle", "str", default="thesis_f450",
        doc="built-in vehicle name or a vehicle TOML path relative to the scenario file"),
    Key("params_file", "str", doc="ArduPilot .param/.parm file (relative path), applied before [params]"),
    Key("mission", "str", doc="QGC WPL 110 mission file (relative path) stored in the vehicle before the run"),
    Key("params", "table", default={}, doc="NAME = value; ArduCopter 3.2 names are converted to 4.x"),
    Key("vehicle_overrides", "table", default={}, doc="dotted vehicle keys: frame.mass_kg = 1.0"),
    Key("effects", "table", default={},
        doc="[effects.NAME] tables: enabled = true/false plus the effect's parameters"),
    Key("wind", "table", doc="steady wind and turbulence (sets the wind effect)"),
    Key("initial", "table", default={}, doc="initial truth state (default: level on the ground at home)"),
    Key("timeline", "list", default=[], doc="[[timeline]] steps, executed in order"),
    Key("faults", "list", default=[], doc="[[faults]] injected at a sim time"),
    Key("expect", "list", default=[], doc="[[expect]] pass/fail checks evaluated over the run"),
)

WIND = (
    Key("speed_m_s", "number", 0.0, 30.0, 0.0, "steady wind speed"),
    Key("direction_deg", "number", 0.0, 360.0, 0.0, "direction the wind blows FROM (0 = from north)"),
    Key("turb_m_s", "number", 0.0, 10.0, 0.0, "turbulence standard deviation"),
)

INITIAL = (
    Key("pn", "number", -1e4, 1e4, 0.0, "north of home, m"),
    Key("pe", "number", -1e4, 1e4, 0.0, "east of home, m"),
    Key("pd", "number", -1e4, 0.0, None, "down (negative = above ground), m"),
    Key("alt_m", "number", 0.0, 1e4, None, "height above ground, m (instead of pd)"),
    Key("roll_deg", "number", -180.0, 180.0, 0.0),
    Key("pitch_deg", "number", -90.0, 90.0, 0.0),
    Key("yaw_deg", "number", -360.0, 360.0, 0.0),
    Key("vn", "number", -50.0, 50.0, 0.0, "m/s"),
    Key("ve", "number", -50.0, 50.0, 0.0, "m/s"),
    Key("vd", "number", -50.0, 50.0, 0.0, "m/s"),
)

FAULT_KINDS = ("motor_failure", "thrust_loss", "gps_loss", "rc_loss")
FAULT = (
    Key("at_s", "number", 0.0, MAX_DURATION_S, REQUIRED, "sim time of the fault"),
    Key("kind", "str", default=REQUIRED, choices=FAULT_KINDS),
    Key("motor", "int", 1, 4, None, "motor number (motor_failure, thrust_loss)"),
    Key("factor", "number", 0.0, 1.0, None,
        "remaining thrust fraction (thrust_loss; motor_failure: 0)"),
    Key("duration_s", "number", 0.0, MAX_DURATION_S, None, "clear the fault after this long"),
    Key("note", "str", default=""),
)

ACTIONS = ("arm", "disarm", "mode", "rc", "replay", "wait", "set_param", "mission_start")
WAIT_UNTIL = ("altitude", "landed", "disarmed", "armed", "mode", "mission_complete")
_COMMON = (
    Key("action", "str", default=None, choices=ACTIONS, doc="what the step does ('mode' if only mode is given)"),
    Key("at_s", "number", 0.0, MAX_DURATION_S, None,
        "sim time to start the step (default: as soon as the previous step is done)"),
    Key("note", "str", default=""),
)
STEP_KEYS = {
    "arm": _COMMON + (Key("force", "bool", default=False, doc="skip the pre-arm checks"),),
    "disarm": _COMMON + (Key("force", "bool", default=False, doc="disarm even when flying"),),
    "mission_start": _COMMON,   # MAV_CMD_MISSION_START: AUTO, auto-armed, the mission started
    "mode": _COMMON + (Key("mode", "mode", default=REQUIRED, doc="ArduCopter mode name or number"),),
    "rc": _COMMON + (
        Key("channel", "int", 1, 16, None, "RC channel (1 roll, 2 pitch, 3 throttle, 4 yaw, 5 mode)"),
        Key("pwm", "number", *PWM, None, "hold this PWM (us)"),
        Key("signal", "table", doc="a signal table (see the signal kinds)"),
        Key("sticks", "table", doc="{ roll, pitch, throttle, yaw } PWM on channels 1-4"),
        Key("wait", "bool", default=False, doc="block the timeline until the signal is over"),
    ),
    "replay": _COMMON + (
        Key("file", "str", default=REQUIRED, doc="DataFlash .bin (RCIN) or .csv (time_s, C1.. or ch1..)"),
        Key("channels", "int_list", 1, 14, [1, 2, 3, 4], "channels to replay"),
        Key("time_offset_s", "number", 0.0, 1e6, None,
            "log time played at the step start (default: the first sample)"),
        Key("duration_s", "number", 0.0, MAX_DURATION_S, None, "stop after this long (default: log end)"),
        Key("wait", "bool", default=False, doc="block the timeline until the replay is over"),
    ),
    "wait": _COMMON + (
        Key("for_s", "number", 0.0, MAX_DURATION_S, None, "wait this long"),
        Key("until", "str", default=None, choices=WAIT_UNTIL, doc="wait for a condition"),
        Key("above_m", "number", -1e4, 1e4, None, "until = altitude: truth altitude above"),
        Key("below_m", "number", -1e4, 1e4, None, "until = altitude: truth altitude below"),
        Key("mode", "mode", default=None, doc="until = mode: this mode"),
        Key("timeout_s", "number", 0.0, MAX_DURATION_S, None,
            "give up (a timeline failure) after this long (default: the rest of the run)"),
    ),
    "set_param": _COMMON + (
        Key("name", "str", default=REQUIRED, doc="parameter name (3.2 names converted)"),
        Key("value", "number", default=REQUIRED),
    ),
}

STICKS = tuple(Key(n, "number", *PWM, None, f"channel {i} PWM") for i, n in
               enumerate(("roll", "pitch", "throttle", "yaw"), start=1))
STICK_CHANNELS = {"roll": 1, "pitch": 2, "throttle": 3, "yaw": 4}

_AMPLITUDE = Key("amplitude", "number", 0.0, 700.0, REQUIRED, "PWM (us)")
_CENTER = Key("center", "number", *PWM, None, "PWM (us); default: the channel's value at the start")
_FROM = Key("from", "number", *PWM, None, "PWM (us); default: the channel's value at the start")
_TO = Key("to", "number", *PWM, REQUIRED, "PWM (us)")
_DURATION = Key("duration_s", "number", 0.001, MAX_DURATION_S, REQUIRED)
_KIND = Key("kind", "str", default=REQUIRED, choices=SIGNAL_KINDS)
SIGNAL_KEYS = {
    "constant": (_KIND, Key("pwm", "number", *PWM, REQUIRED, "PWM (us)")),
    "step": (_KIND, _FROM, _TO, Key("at_s", "number", 0.0, MAX_DURATION_S, 0.0,
                                    "seconds after the signal starts")),
    "ramp": (_KIND, _FROM, _TO, _DURATION),
    "doublet": (_KIND, _CENTER, _AMPLITUDE, Key("width_s", "number", 0.001, 60.0, REQUIRED,
                                                "length of each half")),
    "chirp": (_KIND, _CENTER, _AMPLITUDE, Key("f0_hz", "number", 0.0, 50.0, REQUIRED),
              Key("f1_hz", "number", 0.0, 50.0, REQUIRED), _DURATION),
    "sine": (_KIND, _CENTER, _AMPLITUDE, Key("freq_hz", "number", 0.0, 50.0, REQUIRED), _DURATION),
}


def check_step(raw: Any, path: str, source: str) -> dict:
    """Validate one [[timeline]] step; the action decides which keys are allowed."""
    if not isinstance(raw, dict):
        raise InputError(source, path, raw, "a table")
    action = raw.get("action", "mode" if "mode" in raw else None)
    if action not in STEP_KEYS:
        raise InputError(source, join(path, "action"), action, "one of " + ", ".join(
            repr(a) for a in ACTIONS) + " (or only mode = ...)")
    step = check(raw, STEP_KEYS[action], path, source)
    step["action"] = action
    if action == "rc":
        which = exactly_one(step, ("pwm", "signal", "sticks"), path, source)
        if which == "sticks":
            if step["channel"] is not None:
                raise InputError(source, join(path, "channel"), step["channel"],
                                 "no channel with sticks (they set channels 1-4)")
            sticks = check(step["sticks"], STICKS, join(path, "sticks"), source)
            step["sticks"] = {k: v for k, v in sticks.items() if v is not None}
            if not step["sticks"]:
                raise InputError(source, join(path, "sticks"), {}, "at least one of roll, pitch, throttle, yaw")
        else:
            if step["channel"] is None:
                raise InputError(source, join(path, "channel"), None, "an RC channel in [1, 16] (missing)")
            if which == "pwm":
                step["signal"] = {"kind": "constant", "pwm": step["pwm"]}
            step["signal"] = check_signal(step["signal"], join(path, "signal"), source)
    elif action == "wait":
        which = exactly_one(step, ("for_s", "until"), path, source)
        if which == "until" and step["until"] == "altitude":
            exactly_one(step, ("above_m", "below_m"), path, source)
        if which == "until" and step["until"] == "mode" and step["mode"] is None:
            raise InputError(source, join(path, "mode"), None, "a mode to wait for (missing)")
    return step


def check_signal(raw: Any, path: str, source: str) -> dict:
    if not isinstance(raw, dict):
        raise InputError(source, path, raw, "a table { kind = ..., ... }")
    kind = raw.get("kind")
    if kind not in SIGNAL_KEYS:
        raise InputError(source, join(path, "kind"), kind, "one of " + ", ".join(map(repr, SIGNAL_KINDS)))
    return check(raw, SIGNAL_KEYS[kind], path, source)


# --- documentation --------------------------------------------------------------------
def _key_rows(keys: tuple[Key, ...]) -> list[str]:
    rows = []
    for k in keys:
        if k.default is REQUIRED:
            default = "required"
        elif k.default is None or k.default in ({}, []):
            default = "-"
        else:
            default = repr(k.default).replace("'", '"').replace("True", "true").replace("False", "false")
        rows.append(f"| `{k.name}` | {expected_text(k)} | {default} | {k.doc} |")
    return rows


def reference_markdown() -> str:
    """Key reference for every table, generated from this schema and the expectation kinds."""
    from quad_sitl.scenario.expectations import REGISTRY

    head = ["| key | type / range | default | meaning |", "| --- | --- | --- | --- |"]
    out = []

    def section(title: str, keys: tuple[Key, ...], text: str = "") -> None:
        out.extend([f"### {title}", ""] + ([text, ""] if text else []) + head + _key_rows(keys) + [""])

    section("Top level", TOP_LEVEL)
    section("[wind]", WIND)
    section("[initial]", INITIAL)
    section("[[faults]]", FAULT)
    for action, keys in STEP_KEYS.items():
        section(f"[[timeline]] action = \"{action}\"", keys)
    section("rc sticks", STICKS)
    for kind, keys in SIGNAL_KEYS.items():
        section(f"signal kind = \"{kind}\"", keys)
    for kind, cls in REGISTRY.items():
        section(f"[[expect]] kind = \"{kind}\"", cls.keys, cls.doc)
    return "\n".join(out)
