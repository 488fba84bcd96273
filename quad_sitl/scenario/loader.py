"""Read a scenario TOML file, validate all of it, and resolve what it refers to.

Everything that can be wrong with the input is found here, before a run starts: keys,
types and ranges (schema.py), the vehicle and its overrides and effects, every parameter
(applied to a scratch ParamStore: [params], params_file, set_param steps, fault params),
replay files (read in full) and expectation kinds. The result is a ScenarioSpec of plain,
checked data that the runner executes.
"""

from __future__ import annotations

import bisect
import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore

from quad_sitl.errors import InputError
from quad_sitl.scenario import schema
from quad_sitl.scenario.expectations import REGISTRY as EXPECTATIONS
from quad_sitl.scenario.schema import check, check_step, join
from quad_sitl.vehicle import Vehicle, load_vehicle
from quad_sitl.vehicle.loader import BUILTIN

RC_CHANNELS = 14  # RCIN carries C1..C14


@dataclass
class Recording:
    """RC input from a log: sample times (s, log clock) and PWM per channel; zero-order hold."""

    path: str
    times_s: list[float]
    channels: dict[int, list[int]]

    def value(self, channel: int, t_s: float) -> int:
        i = bisect.bisect_right(self.times_s, t_s + 1e-9) - 1  # tolerate float sums of t
        return self.channels[channel][max(i, 0)]

    @property
    def start_s(self) -> float:
        return self.times_s[0]

    @property
    def end_s(self) -> float:
        return self.times_s[-1]


@dataclass
class ScenarioSpec:
    source: str
    name: str
    description: str
    duration_s: float
    seed: int
    vehicle: Vehicle
    params: list[tuple[str, float]]          # 4.x names, in the order they apply
    params_file: Path | None
    initial: dict | None                     # Plant.set_state keyword arguments
    timeline: list[dict]
    faults: list[dict]
    expect: list[dict]
    recordings: dict[int, Recording] = field(default_factory=dict)  # timeline index -> data
    mission: list[dict] | None = None        # MISSION_ITEM_INT fields of items 1.. (QGC WPL file)

    def build_params(self):
        """A fresh ParamStore with params_file, then [params], applied."""
        from quad_sitl.params.store import ParamStore

        store = ParamStore()
        if self.params_file is not None:
            from quad_sitl.params.files import load_param_file
            load_param_file(store, self.params_file)
        store.set_many(self.params, source=self.source)
        return store


def read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise InputError(path, None, str(path), "an existing scenario TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(path, None, str(exc), "valid TOML") from None
    except OSError as exc:
        raise InputError(path, None, exc.strerror, "a readable file") from None


def load_scenario(path: str | Path) -> ScenarioSpec:
    path = Path(path)
    return parse_scenario(read_toml(path), str(path), path.parent)


def parse_scenario(doc: dict, source: str = "<dict>", base_dir: str | Path = ".") -> ScenarioSpec:
    base_dir = Path(base_dir)
    top = check(doc, schema.TOP_LEVEL, "", source)
    name = top["name"] or Path(source).stem
    vehicle = _vehicle(top, source, base_dir)
    timeline = [check_step(raw, f"timeline[{i}]", source) for i, raw in enumerate(top["timeline"])]
    faults = [_fault(raw, f"faults[{i}]", source) for i, raw in enumerate(top["faults"])]
    vehicle = _effects(vehicle, top, faults, source)
    params_file = None
    if top["params_file"] is not None:
        params_file = _relative_file(top["params_file"], base_dir, source, "params_file")
    params = _params(top["params"], vehicle, source, "params")
    spec = ScenarioSpec(
        source=source, name=name, description=top["description"], duration_s=top["duration_s"],
        seed=top["seed"], vehicle=vehicle, params=params, params_file=params_file,
        initial=_initial(top["initial"], source), timeline=timeline, faults=faults,
        expect=[_expectation(raw, f"expect[{i}]", source) for i, raw in enumerate(top["expect"])],
    )
    _check_params(spec)
    if top["mission"] is not None:
        from quad_sitl.fc import mission_file
        spec.mission = mission_file.read(_relative_file(top["mission"], base_dir, source, "mission"))
    for i, step in enumerate(timeline):
        if step["action"] == "replay":
            spec.recordings[i] = _recording(step, f"timeline[{i}]", base_dir, source)
        if step["action"] in ("mode", "wait") and step.get("mode") is not None:
            step["mode"] = mode_number(step["mode"], f"timeline[{i}].mode", source)
    return spec


# --- pieces ---------------------------------------------------------------------------
def _relative_file(value: str, base_dir: Path, source: str, key: str) -> Path:
    p = Path(value).expanduser()
    p = p if p.is_absolute() else base_dir / p
    if not p.is_file():
        raise InputError(source, key, value, f"an existing file (looked for {p})")
    return p


def _vehicle(top: dict, source: str, base_dir: Path) -> Vehicle:
    name = top["vehicle"]
    if name in BUILTIN:
        vehicle = load_vehicle(name)
    else:
        vehicle = load_vehicle(_relative_file(name, base_dir, source, "vehicle"))
    overrides = _flatten_overrides(top["vehicle_overrides"], source)
    try:
        return vehicle.with_overrides(overrides, source)
    except InputError as e:
        key = e.key or ""
        key = "vehicle_overrides." + key[len("vehicle."):] if key.startswith("vehicle.") else key
        raise InputError(source, key, e.value, e.expected) from None


def _flatten_overrides(table: dict, source: str) -> dict:
    """TOML makes ``frame.mass_kg = 1.0`` a nested table; with_overrides wants dotted keys."""
    flat = {}
    for section, value in table.items():
        if section == "effects":
            for name, etable in schema.check_value(value, schema.Key("effects", "table"),
                                                   "vehicle_overrides.effects", source).items():
                flat[f"effects.{name}"] = etable
        elif isinstance(value, dict) and "value" not in value:
            for key, raw in value.items():
                flat[f"{section}.{key}"] = raw
        else:
            flat[section] = value
    return flat


def _effects(vehicle: Vehicle, top: dict, faults: list[dict], source: str) -> Vehicle:
    """[effects.NAME] and [wind] tables; motor faults need the motor_mismatch effect."""
    tables = {f"effects.{n}": t for n, t in top["effects"].items()}
    if top["wind"] is not None:
        # Sugar for [effects.wind]: steady wind plus turbulence, no gusts unless asked for.
        wind = check(top["wind"], schema.WIND, "wind", source)
        tables["effects.wind"] = {"gust_m_s": 0.0, **wind, **tables.get("effects.wind", {})}
        # Wind acts only through the drag effects: give it one if there is none.
        if not any(n in vehicle.effects or f"effects.{n}" in tables for n in ("parasitic_drag", "rotor_drag")):
            tables["effects.parasitic_drag"] = {}
    if any(f["kind"] in ("motor_failure", "thrust_loss") for f in faults):
        if "motor_mismatch" not in vehicle.effects and "effects.motor_mismatch" not in tables:
            tables["effects.motor_mismatch"] = {}
    return vehicle.with_overrides(tables, source)


def _fault(raw: Any, path: str, source: str) -> dict:
    fault = check(raw, schema.FAULT, path, source)
    if fault["kind"] in ("motor_failure", "thrust_loss") and fault["motor"] is None:
        raise InputError(source, join(path, "motor"), None, "a motor number in [1, 4] (missing)")
    if fault["kind"] == "thrust_loss" and fault["factor"] is None:
        raise InputError(source, join(path, "factor"), None, "the remaining thrust fraction in [0, 1] (missing)")
    if fault["kind"] == "motor_failure" and fault["factor"] is None:
        fault["factor"] = 0.0
    return fault


def _initial(table: dict, source: str) -> dict | None:
    if not table:
        return None
    init = check(table, schema.INITIAL, "initial", source)
    if init["pd"] is not None and init["alt_m"] is not None:
        raise InputError(source, "initial.alt_m", init["alt_m"], "either pd or alt_m, not both")
    pd = -init["alt_m"] if init["alt_m"] is not None else (init["pd"] or 0.0)
    r = math.radians
    return dict(pn=init["pn"], pe=init["pe"], pd=pd, vn=init["vn"], ve=init["ve"], vd=init["vd"],
                roll=r(init["roll_deg"]), pitch=r(init["pitch_deg"]), yaw=r(init["yaw_deg"]))


def _expectation(raw: Any, path: str, source: str) -> dict:
    kind = raw.get("kind") if isinstance(raw, dict) else None
    if kind not in EXPECTATIONS:
        raise InputError(source, join(path, "kind"), kind, "one of " + ", ".join(map(repr, EXPECTATIONS)))
    spec = check(raw, EXPECTATIONS[kind].keys, path, source)
    if spec.get("to_s") is not None and spec["to_s"] < spec.get("from_s", 0.0):
        raise InputError(source, join(path, "to_s"), spec["to_s"], f"at least from_s ({spec['from_s']:g})")
    if "min_m" in spec and spec["max_m"] < spec["min_m"]:
        raise InputError(source, join(path, "max_m"), spec["max_m"], f"at least min_m ({spec['min_m']:g})")
    return spec


def _params(table: dict, vehicle: Vehicle, source: str, path: str) -> list[tuple[str, float]]:
    """[params] in file order; 3.2 names become their 4.x names (gains rescaled)."""
    return [pair for name, value in table.items()
            for pair in param_pairs(name, value, vehicle, source, join(path, name))]


def param_pairs(name: str, value: Any, vehicle: Vehicle, source: str, key: str) -> list[tuple[str, float]]:
    from mavlink_defs.params import BY_NAME
    from quad_sitl.params.convert32 import DROPPED, LEGACY_NAMES, convert_legacy

    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(source, key, value, "a number")
    upper = name.upper()
    if upper in BY_NAME:
        return [(upper, value)]
    if upper in LEGACY_NAMES:
        return convert_legacy(upper, value, frame_x=vehicle.frame == "quad_x")
    if upper in DROPPED:
        raise InputError(source, key, value, f"a 4.x parameter ({upper} was dropped: {DROPPED[upper]})")
    raise InputError(source, key, value, "a known ArduCopter 4.x (or convertible 3.2) parameter name")


def _check_params(spec: ScenarioSpec) -> None:
    """Apply every parameter the run will set to a scratch store, in run order."""
    from quad_sitl.params.store import ParamStore

    store = ParamStore()
    if spec.params_file is not None:
        from quad_sitl.params.files import load_param_file
        load_param_file(store, spec.params_file)
    for name, value in spec.params:
        _set(store, name, value, spec.source, f"params.{name}")
    for i, step in enumerate(spec.timeline):
        if step["action"] == "set_param":
            path = f"timeline[{i}]"
            pairs = param_pairs(step["name"], step["value"], spec.vehicle, spec.source, join(path, "name"))
            for name, value in pairs:
                _set(store, name, value, spec.source, join(path, "value"))
            step["pairs"] = pairs


def _set(store, name: str, value: float, source: str, key: str) -> None:
    try:
        store.set(name, value, source)
    except InputError as e:
        raise InputError(source, key, e.value, e.expected) from None


def mode_number(mode: str | int, key: str, source: str) -> int:
    """ArduCopter mode number for a name or number the emulator flies."""
    from mavlink_defs.modes import BY_NAME, MODES
    from quad_sitl.fc.modes import IMPLEMENTED

    flown = [n for n in MODES if n in IMPLEMENTED or MODES[n] in IMPLEMENTED]
    num = BY_NAME.get(mode.upper()) if isinstance(mode, str) else mode
    if num not in flown:
        raise InputError(source, key, mode, "a flight mode the emulator flies: " + ", ".join(
            f"{MODES[n]} ({n})" for n in flown))
    return num


# --- RC recordings ----------------------------------------------------------------------
def _recording(step: dict, path: str, base_dir: Path, source: str) -> Recording:
    file = _relative_file(step["file"], base_dir, source, join(path, "file"))
    if file.suffix.lower() == ".csv":
        rec = read_rcin_csv(file)
    elif file.suffix.lower() in (".bin", ".log"):
        rec = read_rcin_bin(file)
    else:
        raise InputError(source, join(path, "file"), step["file"], "a .bin DataFlash log or a .csv file")
    missing = [c for c in step["channels"] if c not in rec.channels]
    if missing:
        raise InputError(source, join(path, "channels"), missing[0],
                         f"a channel recorded in {file} ({', '.join(map(str, sorted(rec.channels)))})")
    offset = step["time_offset_s"]
    if offset is not None and not rec.start_s <= offset <= rec.end_s:
        raise InputError(source, join(path, "time_offset_s"), offset,
                         f"a log time in [{rec.start_s:g}, {rec.end_s:g}] s")
    return rec


def read_rcin_csv(path: Path) -> Recording:
    """Columns ``time_s`` and ``C1``.. or ``ch1``.. (us); a header row is required."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except OSError as exc:
        raise InputError(path, None, exc.strerror, "a readable CSV file") from None
    rows = [r for r in rows if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise InputError(path, None, "(empty)", "a header row time_s,C1,C2,... and data rows")
    header = [h.strip().lower() for h in rows[0]]
    if "time_s" not in header:
        raise InputError(path, "header", rows[0], "a time_s column")
    cols = {}
    for i, h in enumerate(header):
        for prefix in ("ch", "c"):
            if h.startswith(prefix) and h[len(prefix):].isdigit() and 1 <= int(h[len(prefix):]) <= 16:
                cols[int(h[len(prefix):])] = i
                break
    if not cols:
        raise InputError(path, "header", rows[0], "channel columns C1.. or ch1..")
    ti = header.index("time_s")
    times, chans = [], {c: [] for c in cols}
    for lineno, row in enumerate(rows[1:], start=2):
        try:
            t = float(row[ti])
            values = {c: int(round(float(row[i]))) for c, i in cols.items()}
        except (ValueError, IndexError):
            raise InputError(path, f"line {lineno}", row, "numbers in every column") from None
        if not math.isfinite(t) or (times and t < times[-1]):
            raise InputError(path, f"line {lineno}.time_s", row[ti], "finite, non-decreasing times")
        times.append(t)
        for c, v in values.items():
            chans[c].append(v)
    if not times:
        raise InputError(path, None, "(no data rows)", "at least one data row")
    return Recording(str(path), times, chans)


def read_rcin_bin(path: Path) -> Recording:
    """RCIN records (TimeUS, C1..C14) of an ArduPilot DataFlash log, via pymavlink."""
    from pymavlink import DFReader

    try:
        reader = DFReader.DFReader_binary(str(path), zero_time_base=True)
    except Exception as exc:  # pymavlink raises assorted errors on a broken file
        raise InputError(path, None, str(exc), "a readable DataFlash .bin log") from None
    times, chans = [], {c: [] for c in range(1, RC_CHANNELS + 1)}
    while True:
        try:
            m = reader.recv_match(type="RCIN")
        except Exception as exc:
            raise InputError(path, None, str(exc), "a readable DataFlash .bin log") from None
        if m is None:
            break
        times.append(m.TimeUS * 1e-6)
        for c in chans:
            chans[c].append(int(getattr(m, f"C{c}", 0)))
    if not times:
        raise InputError(path, "RCIN", None, "a log with RCIN records")
    order = sorted(range(len(times)), key=times.__getitem__)
    return Recording(str(path), [times[i] for i in order], {c: [v[i] for i in order] for c, v in chans.items()})

