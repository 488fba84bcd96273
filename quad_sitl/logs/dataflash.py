"""ArduPilot-format DataFlash (.bin) log writer and log directory.

The formats themselves are data in `mavlink_defs.log_formats`. This module
packs records, buffers them and numbers the log files the way ArduPilot
does, so pymavlink (DFReader, mavlogdump), MAVExplorer, UAV Log Viewer and
Mission Planner read the output like a real ArduCopter log.

Values: callers pass physical values in field order, TimeUS first (an int,
microseconds). Fields with format char c/C/e/E are stored as
round(value * 100) and L as round(value * 1e7); strings (n/N/Z) may be str
(ASCII-encoded, truncated/NUL-padded) or bytes; 'M' is a uint8 mode number.
All other fields are stored as passed (see each format's UNIT/MULT chars).
A value that does not fit (float in an int field, NaN, out of range) takes a
slower path that rounds, maps NaN to 0 and clamps; `coerced` counts those.

Durability: records go into a fixed bytearray (`buffer`, the same memory as a
uint8 array, which pack kernels write whole records into: `pack_kernel`, then
`advance_to`); `flush()` hands the buffered bytes to the OS in one write (no fsync). The buffer only ever holds whole records, so
a process killed with -9 leaves every flushed record readable; only a kill
inside the write() call itself can cut the last record short, which readers
treat as end of file. The caller drives flushing with `maybe_flush(time_us)`
once per loop: it flushes every 0.5 s of sim time, and any write flushes
once the buffer reaches 64 KiB.

Not thread-safe: one writer per thread (the emulator's main loop).
"""

from __future__ import annotations

import operator
import os
import re
import struct
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from mavlink_defs.log_formats import (
    ALL_FORMATS, FMT, FMTU, FORMAT_CHARS, FORMAT_SCALE, HEAD_BYTE1, HEAD_BYTE2, INT_CHARS, MSG,
    MULT, MULTS, MODE, EV, PARM, STRING_CHARS, UNIT, UNITS, LogFormat, validate_formats,
)

FLUSH_BYTES = 64 * 1024
# buffer room past the flush size: what one write or packed group may add before the size check
ROOM_BYTES = 4096
FLUSH_INTERVAL_US = 500_000

# pymavlink's DFReader._parse_next reads FMTU.FmtType from field 0 (TimeUS) and
# crashes when that value is a declared msg id; real logs never have TimeUS < 256.
_FMTU_MIN_TIME_US = 256

# what struct.pack / round() raise for a value the fast path cannot pack
_PACK_ERRORS = (struct.error, TypeError, ValueError, OverflowError)


def _int_range(code: str) -> tuple[int, int]:
    bits = 8 * struct.calcsize(code)
    if code.isupper():
        return 0, (1 << bits) - 1
    return -(1 << (bits - 1)), (1 << (bits - 1)) - 1


def _exact_int(v) -> int | None:
    try:
        return operator.index(v)      # int, bool, numpy integers
    except TypeError:
        return None


class _Spec:
    """One format, precompiled: header bytes, bound Struct.pack, fields to convert."""
    __slots__ = ("fmt", "header", "pack", "pack_into", "length", "scales", "strings", "arrays", "convert",
                 "nfields")

    def __init__(self, fmt: LogFormat):
        self.fmt = fmt
        self.header = bytes((HEAD_BYTE1, HEAD_BYTE2, fmt.msg_id))
        body = struct.Struct("<" + "".join(FORMAT_CHARS[c][0] for c in fmt.fmt))
        self.pack = body.pack
        # header and body straight into the buffer: pack_into(buffer, offset, header, *values)
        self.pack_into = struct.Struct(f"<{len(self.header)}s" + body.format[1:]).pack_into
        self.length = len(self.header) + body.size     # FMT.Length counts the header
        self.scales = tuple((i, FORMAT_SCALE[c]) for i, c in enumerate(fmt.fmt) if c in FORMAT_SCALE)
        self.strings = tuple(i for i, c in enumerate(fmt.fmt) if c in STRING_CHARS)
        self.arrays = tuple(i for i, c in enumerate(fmt.fmt) if c == "a")
        self.convert = bool(self.scales or self.strings or self.arrays)
        self.nfields = len(fmt.fmt)


def _convert(spec: _Spec, values: Sequence) -> list:
    """Fast-path conversion: scale c/C/e/E/L, encode str, pack int16[32] arrays."""
    out = list(values)
    for i, k in spec.scales:
        out[i] = round(out[i] * k)
    for i in spec.strings:
        v = out[i]
        if isinstance(v, str):
            out[i] = v.encode("ascii", "replace")
    for i in spec.arrays:
        out[i] = struct.pack("<32h", *out[i])
    return out


class DataFlashWriter:
    """Write one ArduPilot DataFlash log.

    On construction the log start is written in ArduPilot's order: FMT for
    every format (FMT first), UNIT for every unit char, MULT for every
    multiplier char, FMTU for every format, then `params` as PARM records and
    `messages` as MSG records (put the "ArduCopter V4.x" banner first: UAV Log
    Viewer detects the vehicle from it).
    """

    def __init__(self, path: str | os.PathLike, formats: Iterable[LogFormat] = ALL_FORMATS, *,
                 time_us: int = 0,
                 params: Iterable[tuple[str, float, float]] = (),
                 messages: Iterable[str] = (),
                 flush_bytes: int = FLUSH_BYTES,
                 flush_interval_us: int = FLUSH_INTERVAL_US):
        formats = list(formats)
        names = {f.name for f in formats}
        # the start sequence needs these four; FMT goes first
        formats = [f for f in (FMT, UNIT, MULT, FMTU) if f.name not in names] + formats
        formats.sort(key=lambda f: f.name != FMT.name)
        validate_formats(formats)
        self.path = Path(path)
        self.time_us = int(time_us)       # latest sim time seen; used by write_parm() etc.
        self.coerced = 0                  # records that needed the coercing slow path
        self._formats: list[LogFormat] = []
        self._specs: dict[str, _Spec] = {}
        self._flush_bytes = int(flush_bytes)
        self._mem = bytearray(max(self._flush_bytes, 0) + ROOM_BYTES)   # never resized
        self.buffer = np.frombuffer(self._mem, np.uint8)    # the same memory, for pack kernels
        self.used = 0                     # bytes buffered, whole records only
        self._flushed = 0
        self._flush_interval_us = int(flush_interval_us)
        self._last_flush_us = self.time_us
        for f in formats:
            self._specs[f.name] = _Spec(f)
            self._formats.append(f)
        self._file = open(self.path, "wb", buffering=0)
        try:
            self._write_start(formats, params, messages)
        except BaseException:
            self._file.close()
            raise

    def _write_start(self, formats, params, messages) -> None:
        t = self.time_us
        for f in formats:
            self._write_fmt(f)
        for ch, label in UNITS.items():
            self.write(UNIT.name, t, ord(ch), label)
        for ch, mult in MULTS.items():
            self.write(MULT.name, t, ord(ch), mult)
        for f in formats:
            self._write_fmtu(f)
        for name, value, default in params:
            self.write_parm(name, value, default)
        for text in messages:
            self.write_msg(text)
        self.flush()

    # -- writing -----------------------------------------------------------
    def write(self, name: str, *values) -> None:
        """Append one `name` record; `values` in field order, TimeUS first."""
        spec = self._specs[name]
        n = self.used
        try:
            spec.pack_into(self._mem, n, spec.header, *(_convert(spec, values) if spec.convert else values))
        except _PACK_ERRORS:
            body = self._pack_coerced(spec, values)    # _convert copied: values untouched
            self._mem[n:n + spec.length] = spec.header + body
        self.advance_to(n + spec.length)

    def writer_for(self, name: str) -> Callable[..., None]:
        """A bound `write(name, ...)` for hot loops: skips the name lookup."""
        spec = self._specs[name]
        header, pack_into, convert, length = spec.header, spec.pack_into, spec.convert, spec.length
        mem, limit = self._mem, self._flush_bytes
        flush, coerced = self.flush, self._pack_coerced

        def write_record(*values) -> None:
            n = self.used
            try:
                pack_into(mem, n, header, *(_convert(spec, values) if convert else values))
            except _PACK_ERRORS:
                mem[n:n + length] = header + coerced(spec, values)
            self.used = n = n + length
            if n >= limit:
                flush()

        write_record.__name__ = write_record.__qualname__ = f"write_{name}"
        return write_record

    def advance_to(self, used: int) -> None:
        """A pack kernel wrote whole records into ``buffer[self.used:used]``: keep them, and
        flush once 64 KiB are buffered (as ``write`` does)."""
        self.used = used
        if used >= self._flush_bytes:
            self.flush()

    def _pack_coerced(self, spec: _Spec, values: Sequence) -> bytes:
        """Slow path: round floats into int fields, NaN -> 0, clamp to the C type's range."""
        f = spec.fmt
        if len(values) != spec.nfields:
            raise TypeError(f"{f.name} takes {spec.nfields} values ({f.labels}), got {len(values)}")
        out = []
        for ch, v, label in zip(f.fmt, values, f.labels.split(",")):
            try:
                if ch in FORMAT_SCALE or ch in INT_CHARS:
                    lo, hi = _int_range(FORMAT_CHARS[ch][0])
                    x = _exact_int(v) if ch in INT_CHARS else None   # big ints stay exact
                    if x is None:
                        x = float(v) * FORMAT_SCALE.get(ch, 1.0)
                        x = 0 if x != x else round(min(max(x, lo), hi))
                    out.append(min(max(x, lo), hi))
                elif ch in STRING_CHARS:
                    out.append(v.encode("ascii", "replace") if isinstance(v, str) else bytes(v))
                elif ch == "a":
                    out.append(struct.pack("<32h", *v))
                else:
                    out.append(float(v))
            except (TypeError, ValueError) as exc:
                raise TypeError(f"{f.name}.{label} ({ch}): cannot store {v!r}: {exc}") from None
        self.coerced += 1
        return spec.pack(*out)

    def _write_fmt(self, f: LogFormat) -> None:
        self.write(FMT.name, f.msg_id, self._specs[f.name].length, f.name, f.fmt, f.labels)

    def _write_fmtu(self, f: LogFormat) -> None:
        t = max(self.time_us, _FMTU_MIN_TIME_US)
        self.write(FMTU.name, t, f.msg_id, f.units, f.mults)

    def add_format(self, fmt: LogFormat) -> None:
        """Declare a further message type mid-log (writes its FMT and FMTU now)."""
        validate_formats(self._formats + [fmt])
        self._specs[fmt.name] = _Spec(fmt)
        self._formats.append(fmt)
        self._write_fmt(fmt)
        self._write_fmtu(fmt)

    # -- convenience records ------------------------------------------------
    def _t(self, time_us: int | None) -> int:
        return self.time_us if time_us is None else time_us

    def write_parm(self, name: str, value: float, default: float, time_us: int | None = None) -> None:
        self.write(PARM.name, self._t(time_us), name, value, default)

    def write_msg(self, text: str, time_us: int | None = None) -> None:
        self.write(MSG.name, self._t(time_us), text)

    def write_mode(self, mode_num: int, reason: int, time_us: int | None = None) -> None:
        # ArduPilot logs the mode number twice (Mode is the 'M' field, ModeNum its alias)
        self.write(MODE.name, self._t(time_us), mode_num, mode_num, reason)

    def write_event(self, event_id: int, time_us: int | None = None) -> None:
        self.write(EV.name, self._t(time_us), int(event_id))

    # -- flushing -----------------------------------------------------------
    def maybe_flush(self, time_us: int) -> bool:
        """Record the sim time; flush if 0.5 s of sim time passed or 64 KiB are buffered."""
        self.time_us = time_us
        if (time_us - self._last_flush_us >= self._flush_interval_us
                or self.used >= self._flush_bytes):
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Hand every buffered (whole) record to the OS; no fsync."""
        self._last_flush_us = self.time_us
        n = self.used
        if not n:
            return
        if self._file is None:
            raise ValueError(f"{self.path}: write to a closed DataFlash log")
        view = memoryview(self._mem)[:n]
        while view:
            view = view[self._file.write(view):]
        self._file.flush()
        self._flushed += n
        self.used = 0

    def close(self, fsync: bool = True) -> None:
        """Flush, optionally fsync, and close. Idempotent."""
        if self._file is None:
            return
        try:
            self.flush()
            if fsync:
                os.fsync(self._file.fileno())
        finally:
            self._file.close()
            self._file = None

    @property
    def closed(self) -> bool:
        return self._file is None

    @property
    def size(self) -> int:
        """Bytes written so far, buffered ones included."""
        return self._flushed + self.used

    @property
    def formats(self) -> tuple[LogFormat, ...]:
        return tuple(self._formats)

    def __enter__(self) -> "DataFlashWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


_LOG_RE = re.compile(r"^(\d{8})\.BIN$", re.IGNORECASE)


class LogDirectory:
    """ArduPilot log numbering: 00000001.BIN, 00000002.BIN, ... and LASTLOG.TXT."""

    LASTLOG = "LASTLOG.TXT"

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)

    def log_path(self, num: int) -> Path:
        return self.path / f"{num:08d}.BIN"

    def last_log_num(self) -> int:
        """Number in LASTLOG.TXT, or 0 when missing or unreadable."""
        try:
            return int((self.path / self.LASTLOG).read_text(encoding="ascii").strip() or 0)
        except (OSError, ValueError):
            return 0

    def list_logs(self) -> list[tuple[int, Path, int, float]]:
        """(num, path, size bytes, mtime) for every NNNNNNNN.BIN, by number."""
        logs = []
        for p in self.path.iterdir():
            m = _LOG_RE.match(p.name)
            if m and p.is_file():
                st = p.stat()
                logs.append((int(m.group(1)), p, st.st_size, st.st_mtime))
        return sorted(logs)

    def new_log(self) -> Path:
        """Reserve the next number (empty file created), update LASTLOG.TXT, return the path."""
        existing = [num for num, *_ in self.list_logs()]
        num = max([self.last_log_num(), *existing]) + 1
        while True:
            path = self.log_path(num)
            try:
                with open(path, "xb"):    # exclusive: never clobber a log
                    break
            except FileExistsError:
                num += 1
        self._write_lastlog(num)
        return path

    def open_new(self, formats: Iterable[LogFormat] = ALL_FORMATS, **kwargs) -> DataFlashWriter:
        """new_log() and a DataFlashWriter on it."""
        return DataFlashWriter(self.new_log(), formats, **kwargs)

    def _write_lastlog(self, num: int) -> None:
        # temp file + os.replace so a reader never sees a half-written number
        final = self.path / self.LASTLOG
        tmp = self.path / f".{self.LASTLOG}.{os.getpid()}.tmp"
        with open(tmp, "w", encoding="ascii", newline="") as f:
            f.write(f"{num}\r\n")        # ArduPilot writes "%u\r\n"
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, final)
