"""Load and validate vehicle and model files (TOML).

A value is either a bare number or a table ``{ value = ..., units = "...", source = "..." }``.
Units, when given, must match the schema. Effects live under ``[effects.NAME]`` with
``enabled`` and the effect's own parameters.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore

from quad_sitl.errors import InputError
from quad_sitl.vehicle.schema import FIELDS, FRAMES, TOP_LEVEL_KEYS

DATA_DIR = Path(__file__).parent / "data"
BUILTIN = {p.stem: p for p in sorted(DATA_DIR.glob("*.toml"))}
DEFAULT_VEHICLE = "thesis_f450"


@dataclass
class Vehicle:
    """Vehicle constants (flat, by schema key) plus the enabled effects and their params."""

    name: str
    description: str
    frame: str
    values: dict[str, float]
    sources: dict[str, str]
    effects: dict[str, dict[str, float]] = field(default_factory=dict)
    path: str = "<builtin>"

    def __getattr__(self, key: str) -> float:
        values = self.__dict__.get("values")
        if values is not None and key in values:
            return values[key]
        raise AttributeError(key)

    def copy(self) -> "Vehicle":
        return copy.deepcopy(self)

    def with_overrides(self, overrides: dict[str, Any], source: str) -> "Vehicle":
        """Return a copy with ``section.key`` values and ``effects.NAME`` tables replaced."""
        v = self.copy()
        for dotted, raw in overrides.items():
            parts = dotted.split(".")
            if parts[0] == "effects":
                if len(parts) == 1:
                    for name, table in _require_table(raw, source, "effects").items():
                        _apply_effect(v, name, table, source)
                else:
                    _apply_effect(v, parts[1], raw, source)
                continue
            key = parts[-1]
            spec = _FIELD_BY_KEY.get(key)
            if spec is None or (len(parts) == 2 and parts[0] != spec.section):
                raise InputError(source, f"vehicle.{dotted}", raw, "one of " + ", ".join(
                    f"{f.section}.{f.key}" for f in FIELDS))
            v.values[key] = _number(raw, spec, source, f"vehicle.{spec.section}.{key}")
        return v


_FIELD_BY_KEY = {f.key: f for f in FIELDS}


def _require_table(raw: Any, source: str, key: str) -> dict:
    if not isinstance(raw, dict):
        raise InputError(source, key, raw, "a table")
    return raw


def _number(raw: Any, spec, source: str, key: str) -> float:
    units = None
    if isinstance(raw, dict):
        unknown = set(raw) - {"value", "units", "source"}
        if unknown or "value" not in raw:
            raise InputError(source, key, raw, "a number or { value = N, units = \"...\", source = \"...\" }")
        units = raw.get("units")
        raw = raw["value"]
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise InputError(source, key, raw, f"a number in {spec.units}")
    val = float(raw)
    if not math.isfinite(val) or not (spec.lo <= val <= spec.hi):
        raise InputError(source, key, raw, f"a value in [{spec.lo:g}, {spec.hi:g}] {spec.units}")
    if units is not None and units != spec.units:
        raise InputError(source, key + ".units", units, f"units {spec.units!r}")
    if getattr(spec, "integer", False) and val != int(val):
        raise InputError(source, key, raw, "a whole number")
    return val


def _apply_effect(v: Vehicle, name: str, table: Any, source: str) -> None:
    from quad_sitl.sim.effects import REGISTRY

    key = f"effects.{name}"
    if name not in REGISTRY:
        raise InputError(source, key, name, "an effect name, one of " + ", ".join(sorted(REGISTRY)))
    table = _require_table(table, source, key)
    effect_cls = REGISTRY[name]
    specs = {p.name: p for p in effect_cls.params}
    enabled = table.get("enabled", True)
    if not isinstance(enabled, bool):
        raise InputError(source, key + ".enabled", enabled, "true or false")
    params = dict(v.effects.get(name, {})) if name in v.effects else {p.name: p.default for p in effect_cls.params}
    for pkey, raw in table.items():
        if pkey == "enabled":
            continue
        spec = specs.get(pkey)
        if spec is None:
            raise InputError(source, f"{key}.{pkey}", raw, "a parameter of " + name + ": " + (
                ", ".join(specs) or "(none)"))
        params[pkey] = _number(raw, spec, source, f"{key}.{pkey}")
    if enabled:
        v.effects[name] = params
    else:
        v.effects.pop(name, None)


def _read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise InputError(path, None, str(path), "an existing TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(path, None, str(exc), "valid TOML") from None
    except OSError as exc:
        raise InputError(path, None, str(exc), "a readable file") from None


def parse_vehicle(doc: dict, source: str) -> Vehicle:
    unknown = sorted(set(doc) - set(TOP_LEVEL_KEYS))
    if unknown:
        raise InputError(source, unknown[0], doc[unknown[0]], "one of " + ", ".join(TOP_LEVEL_KEYS))
    frame = doc.get("frame_layout", "quad_x")
    if frame not in FRAMES:
        raise InputError(source, "frame_layout", frame, "one of " + ", ".join(FRAMES))
    values: dict[str, float] = {}
    sources: dict[str, str] = {}
    sections = {f.section for f in FIELDS}
    for sec in sections:
        table = doc.get(sec, {})
        if not isinstance(table, dict):
            raise InputError(source, sec, table, "a table")
        allowed = {f.key for f in FIELDS if f.section == sec}
        for k in table:
            if k not in allowed:
                raise InputError(source, f"{sec}.{k}", table[k], "one of " + ", ".join(sorted(allowed)))
    for spec in FIELDS:
        table = doc.get(spec.section, {})
        key = f"{spec.section}.{spec.key}"
        if spec.key not in table:
            if spec.default is None:
                raise InputError(source, key, None, f"a value in {spec.units} (missing)")
            values[spec.key] = float(spec.default)
            sources[spec.key] = "schema default"
            continue
        raw = table[spec.key]
        values[spec.key] = _number(raw, spec, source, key)
        if isinstance(raw, dict) and "source" in raw:
            sources[spec.key] = str(raw["source"])
    if values["cell_empty_v"] >= values["cell_full_v"]:
        raise InputError(source, "battery.cell_empty_v", values["cell_empty_v"], "below battery.cell_full_v")
    if values["pwm_min_us"] >= values["pwm_max_us"]:
        raise InputError(source, "motor.pwm_min_us", values["pwm_min_us"], "below motor.pwm_max_us")
    v = Vehicle(
        name=str(doc.get("name", "vehicle")),
        description=str(doc.get("description", "")),
        frame=frame,
        values=values,
        sources=sources,
        path=str(source),
    )
    effects = doc.get("effects", {})
    for name, table in _require_table(effects, source, "effects").items():
        _apply_effect(v, name, table, source)
    return v


def load_vehicle(name_or_path: str | Path | None = None) -> Vehicle:
    """Load a built-in vehicle by name, or a vehicle/model TOML file by path."""
    if name_or_path is None:
        name_or_path = DEFAULT_VEHICLE
    s = str(name_or_path)
    if s in BUILTIN:
        path = BUILTIN[s]
    else:
        path = Path(s)
        if not path.exists():
            raise InputError(s, None, s, "a vehicle file path or a built-in vehicle: " + ", ".join(BUILTIN))
    return parse_vehicle(_read_toml(path), str(path))
