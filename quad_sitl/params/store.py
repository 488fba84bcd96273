"""The parameter store: validated values, change notification and crash-safe persistence.

Values live in a dict keyed by name (ints for integer types, floats for FLOAT). ``set``
validates before it changes anything; ``version`` counts changes so consumers can cache
derived gains and refresh when it moves. With a ``state_dir`` every explicitly set value is
saved to ``state_dir/params.parm`` (like ArduPilot's eeprom.bin: only what was set, so a
later defaults file still applies to the rest).

Saving never runs inside ``set``: a set marks the store dirty and a background writer
(quad_sitl.params.saver.DebouncedSaver) saves ``SAVE_DELAY_S`` later (every set in that window lands in one write: write a temp file, fsync,
rename, fsync the directory), so a flood of PARAM_SETs costs the 400 Hz tick nothing. ``flush()``
saves now (the run loop calls it before a reboot re-reads the file, and ``close()`` at exit;
an atexit hook flushes any store left open). A kill -9 loses at most the sets of the last
window and never leaves a torn file.
"""

from __future__ import annotations

import contextlib
import difflib
import math
import numbers
import os
import struct
import threading
from pathlib import Path
from typing import Callable, Iterable, Iterator

from mavlink_defs.params import INT_RANGE, MAV_TYPE, PARAMS, Param
from quad_sitl.errors import InputError
from quad_sitl.params.saver import DebouncedSaver

STATE_FILE = "params.parm"
SAVE_DELAY_S = 0.5      # wall time from the first unsaved set to its write (the kill -9 loss window)

Subscriber = Callable[[str, float], None]
_REQUIRED = object()


class ParamError(InputError):
    """A parameter write that was refused; the store is unchanged."""

    def __init__(self, source: str, name: str, value: object, expected: str):
        self.param = name
        super().__init__(source, name, value, expected)


class UnknownParamError(ParamError, KeyError):
    """An unknown parameter name; also a KeyError so ``except KeyError`` fallbacks keep working."""

    def __str__(self) -> str:  # KeyError would repr() the message
        return self.message()


def float32(x: float) -> float:
    """The value as a C float, which is what ArduPilot stores and sends."""
    return struct.unpack("<f", struct.pack("<f", float(x)))[0]


def fmt_number(x: float) -> str:
    """Exact, short text for a number: 1500 not 1500.0, 0.135 not 0.13500000536."""
    x = float(x)
    return str(int(x)) if x.is_integer() and abs(x) < 1e15 else repr(x)


def ardupilot_int(value: float, type_name: str) -> int:
    """AP_Param::set_float for integers: add +-0.01, truncate toward zero, clamp to the C type."""
    v = value + (0.01 if value >= 0 else -0.01)
    lo, hi = INT_RANGE[type_name]
    return max(lo, min(hi, int(v)))


class ParamStore:
    """All parameters of one vehicle, in table order."""

    def __init__(self, table: Iterable[Param] = PARAMS, state_dir: str | os.PathLike | None = None):
        self._all: tuple[Param, ...] = tuple(table)
        self._spec = {p.name: p for p in self._all}
        self._enablers = frozenset(p.enabled_by for p in self._all if p.enabled_by)
        self._defaults = {p.name: self._coerce(p, p.default) for p in self._all}
        self.values: dict[str, float] = dict(self._defaults)
        self.layout_version = 0
        self._refresh_visible()
        self._saved: set[str] = set()  # explicitly set names: what persistence keeps
        self.version = 0
        self.warnings: list[str] = []
        self._subscribers: list[Subscriber] = []
        self._group_subscribers: list[tuple[frozenset, Callable[[], None]]] = []
        self._lock = threading.RLock()
        self.state_dir = Path(state_dir) if state_dir is not None else None
        self._saver = None                # the debounced writer of state_dir/params.parm
        if self.state_dir is not None:
            self._saver = DebouncedSaver(self.state_dir / STATE_FILE, self._locked_state_text, SAVE_DELAY_S,
                                         "param-writer")
            self.state_dir.mkdir(parents=True, exist_ok=True)
            self._load_state()

    def _refresh_visible(self) -> None:
        """The published table: a group behind an ENABLE shows only while it is not 0 (AP_Param's
        AP_PARAM_FLAG_ENABLE); hidden values are kept, and files may still set them."""
        self.table: tuple[Param, ...] = tuple(p for p in self._all
                                              if not p.enabled_by or self.values[p.enabled_by] != 0)
        self._index = {p.name: i for i, p in enumerate(self.table)}
        self.layout_version += 1

    def _layout_check(self, changed) -> None:
        if self._enablers and any(name in self._enablers for name, _ in changed):
            self._refresh_visible()

    # --- lookup ---------------------------------------------------------------------
    @property
    def count(self) -> int:
        return len(self.table)

    def __len__(self) -> int:
        return len(self.table)

    def __iter__(self) -> Iterator[str]:
        return iter(self._index)

    def __contains__(self, name: object) -> bool:
        """A published name (a hidden group's are not, until their ENABLE is set)."""
        return name in self._index

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def get(self, name: str, default=_REQUIRED) -> float:
        """Current value; an unknown name returns ``default`` if given, else raises UnknownParamError."""
        try:
            return self.values[name]
        except KeyError:
            if default is not _REQUIRED:
                return default
            raise self._unknown("params", name, None) from None

    def items(self) -> Iterator[tuple[str, float]]:
        for p in self.table:
            yield p.name, self.values[p.name]

    def with_defaults(self) -> Iterator[tuple[str, float, float]]:
        """(name, value, default) in table order, e.g. for PARM log records or param.pck."""
        for p in self.table:
            yield p.name, self.values[p.name], self._defaults[p.name]

    def spec(self, name: str) -> Param:
        return self._spec[name]

    def index_of(self, name: str) -> int | None:
        """Wire index (PARAM_VALUE.param_index), or None for an unknown name."""
        return self._index.get(name)

    def name_at(self, index: int) -> str | None:
        return self.table[index].name if 0 <= index < len(self.table) else None

    def defaults_for(self, name: str) -> float:
        """Current default (the table's, or one loaded from a defaults file)."""
        return self._defaults[name]

    def mav_type(self, name: str) -> int:
        """MAV_PARAM_TYPE: INT8 2, INT16 4, INT32 6, REAL32 9."""
        return MAV_TYPE[self._spec[name].type]

    def values_as_float(self, name: str) -> float:
        """The value as the C float that PARAM_VALUE carries."""
        return float32(self.values[name])

    def is_saved(self, name: str) -> bool:
        return name in self._saved

    # --- validation -----------------------------------------------------------------
    def validate(self, name: str, value: object, source: str = "mavlink") -> float:
        """The value as it would be stored, or ParamError naming the param, value and range."""
        p = self._spec.get(name)
        if p is None:
            raise self._unknown(source, name, value)
        span = f"[{fmt_number(p.lo)}, {fmt_number(p.hi)}]" + (f" {p.units}" if p.units else "")
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ParamError(source, name, value, f"a number in {span}")
        v = float(value)
        if not math.isfinite(v):
            raise ParamError(source, name, v, f"a finite number in {span}")
        if p.type == "FLOAT":
            # compare as C floats: a GCS echoing float32(0.01) must pass a 0.01 bound
            ok = float32(p.lo) <= float32(v) <= float32(p.hi)
        else:
            stored = int(v + (0.01 if v >= 0 else -0.01))
            ok = p.lo <= stored <= p.hi
        if not ok:
            raise ParamError(source, name, v, f"a value in {span}")
        return self._coerce(p, v)

    @staticmethod
    def _coerce(p: Param, v: float) -> float:
        return float(v) if p.type == "FLOAT" else ardupilot_int(float(v), p.type)

    def _unknown(self, source: str, name: str, value: object) -> UnknownParamError:
        close = difflib.get_close_matches(str(name).upper(), self._spec, n=3, cutoff=0.7)
        hint = f" (did you mean {', '.join(close)}?)" if close else " (see docs/params.md)"
        return UnknownParamError(source, name, value, "a known ArduCopter 4.x parameter name" + hint)

    # --- changes --------------------------------------------------------------------
    def set(self, name: str, value: object, source: str = "mavlink") -> float:
        """Validate and store one value; returns the stored value (ints rounded like ArduPilot)."""
        return float(self.set_many([(name, value)], source)[0][1])

    def set_many(self, items, source: str = "mavlink") -> list[tuple[str, float]]:
        """Validate every (name, value) first, then apply all and save once; nothing applies on error."""
        pairs = list(items.items()) if isinstance(items, dict) else list(items)
        checked = [(name, self.validate(name, value, source)) for name, value in pairs]
        changed = []
        with self._lock:
            newly_saved = {name for name, _ in checked} - self._saved
            for name, v in checked:
                if self.values[name] != v:
                    self.values[name] = v
                    changed.append((name, v))
                self._saved.add(name)
            self.version += len(changed)
            self._layout_check(changed)
        if self._saver is not None and (changed or newly_saved):
            self._saver.mark()            # outside the lock: a closed store writes at once
        self._notify(changed)
        return checked

    def set_volatile(self, name: str, value: object, source: str = "mavlink") -> float:
        """Validate and store one value that is not persisted (e.g. an SRn_ rate a GCS asked for)."""
        v = self.validate(name, value, source)
        with self._lock:
            changed = self.values[name] != v
            if changed:
                self.values[name] = v
                self.version += 1
                self._layout_check([(name, v)])
        if changed:
            self._notify([(name, v)])
        return v

    def set_defaults(self, items, source: str = "defaults") -> list[tuple[str, float]]:
        """Replace defaults (like ArduPilot --defaults): saved values still win; not persisted."""
        pairs = list(items.items()) if isinstance(items, dict) else list(items)
        checked = [(name, self.validate(name, value, source)) for name, value in pairs]
        changed = []
        with self._lock:
            for name, v in checked:
                self._defaults[name] = v
                if name not in self._saved and self.values[name] != v:
                    self.values[name] = v
                    changed.append((name, v))
            self.version += len(changed)
            self._layout_check(changed)
        self._notify(changed)
        return checked

    def wipe(self) -> None:
        """Back to the defaults; forget and delete the saved values (ArduPilot -w)."""
        with (self._saver.exclusive if self._saver is not None else contextlib.nullcontext()), self._lock:
            changed = [(n, d) for n, d in self._defaults.items() if self.values[n] != d]
            self.values = dict(self._defaults)
            self._saved.clear()
            self.version += len(changed)
            self._layout_check(changed)
            if self._saver is not None:
                self._saver.forget()
                try:
                    (self.state_dir / STATE_FILE).unlink()
                except FileNotFoundError:
                    pass
        self._notify(changed)

    def subscribe(self, callback: Subscriber) -> Callable[[], None]:
        """Call ``callback(name, value)`` after each change; returns an unsubscribe function."""
        self._subscribers.append(callback)
        return lambda: self._subscribers.remove(callback) if callback in self._subscribers else None

    def subscribe_group(self, names, callback: Callable[[], None]) -> Callable[[], None]:
        """Call ``callback()`` once after each change (set, set_many, set_defaults, wipe) that
        touches one of ``names`` (a consumer's group, mavlink_defs.params.group); returns an
        unsubscribe function."""
        entry = (frozenset(names), callback)
        self._group_subscribers.append(entry)
        return lambda: self._group_subscribers.remove(entry) if entry in self._group_subscribers else None

    def _notify(self, changed: list[tuple[str, float]]) -> None:
        for name, v in changed:
            for cb in list(self._subscribers):
                cb(name, v)
        if changed and self._group_subscribers:
            touched = {name for name, _ in changed}
            for names, cb in list(self._group_subscribers):
                if not names.isdisjoint(touched):
                    cb()

    # --- persistence ----------------------------------------------------------------
    @property
    def save_delay_s(self) -> float:
        """Seconds from a set to its write (the debounce window)."""
        return self._saver.delay_s if self._saver is not None else SAVE_DELAY_S

    @save_delay_s.setter
    def save_delay_s(self, seconds: float) -> None:
        if self._saver is not None:
            self._saver.delay_s = seconds

    @property
    def saves(self) -> int:
        """Files written (a flood of sets is one or two)."""
        return self._saver.saves if self._saver is not None else 0

    @property
    def dirty(self) -> bool:
        """Sets not yet on disk."""
        return self._saver is not None and self._saver.dirty

    def flush(self) -> None:
        """Save now if anything is unsaved (a no-op otherwise)."""
        if self._saver is not None:
            self._saver.flush()

    def save(self) -> None:
        """Write the explicitly set values to state_dir/params.parm now, atomically."""
        if self._saver is not None:
            self._saver.mark()
            self._saver.flush()

    def close(self) -> None:
        """Flush and stop the writer; later sets (the store stays usable) are saved at once."""
        if self._saver is not None:
            self._saver.close()

    def __enter__(self) -> "ParamStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _state_text(self) -> str:
        from quad_sitl.params.files import format_lines

        lines = format_lines(self, [p.name for p in self._all if p.name in self._saved])
        return "# quad_sitl saved parameters (values set on this vehicle; defaults are not listed)\n" + lines

    def _locked_state_text(self) -> str:
        with self._lock:
            return self._state_text()

    def _load_state(self) -> None:
        from quad_sitl.params.files import parse_param_file, remove_stale_temp_files

        assert self.state_dir is not None
        remove_stale_temp_files(self.state_dir / STATE_FILE)
        path = self.state_dir / STATE_FILE
        if not path.exists():
            return
        for name, value, lineno in parse_param_file(path):
            where = f"{path}:{lineno}"
            if name not in self._spec:
                self.warnings.append(f"{where}: unknown parameter {name} in the saved store, ignored")
                continue
            try:
                v = self.validate(name, value, where)
            except ParamError as e:
                self.warnings.append(f"{e} (saved value ignored)")
                continue
            self.values[name] = v
            self._saved.add(name)
        if self._saved:
            self.version += 1
            self._refresh_visible()


