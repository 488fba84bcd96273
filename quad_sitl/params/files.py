"""Parameter files: Mission Planner ``NAME,VALUE``, MAVProxy ``NAME VALUE`` (and QGC's tab format).

Loading checks every line before applying any, so a bad file changes nothing. Copter
3.2/3.3 names are converted to 4.x on the way in (convert32). Writes are atomic: a temp
file in the same directory, flushed and fsynced, then os.replace over the target.
"""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from quad_sitl.errors import InputError
from quad_sitl.params.convert32 import DROPPED, convert_legacy, is_x_frame
from quad_sitl.params.store import ParamError, ParamStore, fmt_number

LINE_FORMAT = ("NAME,VALUE (Mission Planner) or NAME VALUE (MAVProxy), "
               "e.g. ATC_RAT_RLL_P,0.135; '#' starts a comment")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,15}$")


@dataclass
class LoadResult:
    applied: list[tuple[str, float]] = field(default_factory=list)  # (4.x name, stored value)
    warnings: list[str] = field(default_factory=list)


def parse_param_file(path) -> list[tuple[str, float, int]]:
    """(NAME, value, line number) for every parameter line; InputError names file:line on a bad one."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(str(path), None, "no such file", "an existing parameter file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(str(path), None, type(e).__name__, "a readable UTF-8 text parameter file") from None
    out = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        fields = line.replace(",", " ").split()
        if len(fields) >= 4 and fields[0].isdigit() and fields[1].isdigit():
            fields = fields[2:]  # QGC: vehicle-id component-id NAME VALUE TYPE
        where = f"{path}:{lineno}"
        if len(fields) < 2 or not _NAME.match(fields[0]):
            raise InputError(where, None, raw.strip(), LINE_FORMAT)
        try:
            value = float(fields[1])
        except ValueError:
            raise InputError(where, fields[0].upper(), fields[1], "a number, " + LINE_FORMAT) from None
        if value != value or value in (float("inf"), float("-inf")):
            raise InputError(where, fields[0].upper(), fields[1], "a finite number")
        out.append((fields[0].upper(), value, lineno))  # extra fields ignored, as MAVProxy does
    return out


def load_param_file(store: ParamStore, path, as_defaults: bool = False,
                    ignore_unknown: bool = False) -> LoadResult:
    """Apply a parameter file to ``store`` (as values, or as defaults), all-or-nothing.

    Legacy Copter 3.2/3.3 names are converted; a 4.x name given in the same file wins over a
    converted one (ArduPilot skips a conversion when the new name is already set).
    """
    entries = parse_param_file(path)
    frame = store.get("FRAME_TYPE") if "FRAME_TYPE" in store else 1
    for name, value, _ in entries:
        if name in ("FRAME", "FRAME_TYPE"):
            frame = value  # the conversion uses the frame the file describes
    frame_x = is_x_frame(frame)

    result = LoadResult()
    explicit: dict[str, float] = {}
    converted: dict[str, float] = {}
    errors: list[InputError] = []
    for name, value, lineno in entries:
        where = f"{path}:{lineno}"
        try:
            if name in store:
                explicit[name] = store.validate(name, value, where)
                continue
            pairs = convert_legacy(name, value, frame_x)
            if pairs:
                for new, new_value in pairs:
                    converted[new] = store.validate(new, new_value, f"{where} ({name} {fmt_number(value)} -> {new})")
            elif name in DROPPED:
                result.warnings.append(f"{where}: {name} is a Copter 3.x parameter with no 4.x equivalent "
                                       f"({DROPPED[name]}); ignored")
            elif ignore_unknown:
                result.warnings.append(f"{where}: unknown parameter {name} ignored")
            else:
                store.validate(name, value, where)  # raises the unknown-name error
        except ParamError as e:
            errors.append(e)
    if errors:
        first = errors[0]
        more = f" ({len(errors) - 1} more bad line(s) in this file; nothing was applied)" if len(errors) > 1 \
            else " (nothing was applied)"
        raise ParamError(first.source, first.key, first.value, first.expected + more)

    final = {**converted, **explicit}
    if as_defaults:
        result.applied = store.set_defaults(final, source=str(path))
    else:
        result.applied = store.set_many(final, source=str(path))
    return result


def format_lines(store: ParamStore, names=None) -> str:
    """MAVProxy-style ``NAME VALUE`` lines (name padded to 16), exact values."""
    names = list(store) if names is None else names
    return "".join(f"{n:<16} {fmt_number(store[n])}\n" for n in names)


def save_param_file(store: ParamStore, path) -> None:
    """Write every parameter in MAVProxy format, atomically."""
    header = f"# quad_sitl parameters ({store.count}), MAVProxy format: NAME VALUE\n"
    atomic_write_text(Path(path), header + format_lines(store))


def atomic_write_text(path: Path, text: str) -> None:
    """Replace ``path`` with ``text`` so that a crash at any point leaves the old or the new file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:  # make the rename itself durable
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError:
        pass


def remove_stale_temp_files(path: Path) -> None:
    """Delete temp files a killed writer left next to ``path`` (the target itself is intact)."""
    for stale in Path(path).parent.glob(f".{Path(path).name}.*.tmp"):
        try:
            stale.unlink()
        except OSError:
            pass
