"""QGC WPL 110 mission files, as Mission Planner and MAVProxy ``wp save`` write them.

First line ``QGC WPL 110``; then one line per item, tab (or space) separated:
``seq current frame command param1 param2 param3 param4 x(lat deg) y(lon deg) z(alt m) autocontinue``.
Line 1 (seq 0) is home and is not stored (the vehicle's home is item 0). ``read`` returns the
items 1.. as MISSION_ITEM_INT fields (x, y degE7 in global frames); a bad file raises InputError
naming the file, the line and the value. ``write`` is the inverse, with home as item 0.
"""

from __future__ import annotations

import math
from pathlib import Path

from quad_sitl.errors import InputError
from quad_sitl.fc.mission import MAX_COMMANDS, check_item, xy_scale

HEADER = "QGC WPL 110"


def read(path: str | Path) -> list[dict]:
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(str(path), None, getattr(e, "strerror", None) or str(e), "a readable QGC WPL 110 text file")
    if not lines or lines[0].strip() != HEADER:
        raise InputError(str(path), "line 1", lines[0].strip() if lines else "", f"'{HEADER}'")
    items = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        f = line.split()
        where = f"line {n}"
        if len(f) != 12:
            raise InputError(str(path), where, line.strip(), "12 fields: seq current frame command p1 p2 p3 p4 "
                             "lat lon alt autocontinue")
        try:
            seq, current, frame, command = (int(v) for v in f[:4])
            p1, p2, p3, p4, lat, lon, alt = (float(v) for v in f[4:11])
            auto = int(f[11])
        except ValueError:
            raise InputError(str(path), where, line.strip(), "integers for seq, current, frame, command and "
                             "autocontinue, numbers elsewhere") from None
        if seq != len(items):
            raise InputError(str(path), f"{where}: seq", seq, f"{len(items)} (items numbered from 0 in order)")
        if not all(math.isfinite(v) for v in (lat, lon, alt)):
            raise InputError(str(path), f"{where}: location", f"{lat} {lon} {alt}", "finite numbers")
        scale = xy_scale(frame, command)
        item = dict(frame=frame, command=command, current=current, autocontinue=auto, param1=p1, param2=p2,
                    param3=p3, param4=p4, x=int(round(lat * scale)), y=int(round(lon * scale)), z=alt)
        if seq > 0:
            result = check_item(item)
            if result != 0:
                what = {3: "a mission command this vehicle executes", 10: "a latitude within +-90 deg",
                        11: "a longitude within +-180 deg"}.get(result, "a valid mission item")
                value = command if result == 3 else lat if result == 10 else lon
                raise InputError(str(path), where, value, what)
        items.append(item)
    if len(items) > MAX_COMMANDS:
        raise InputError(str(path), None, f"{len(items)} items", f"at most {MAX_COMMANDS} (home included)")
    return items[1:]


def write(path: str | Path, home, items: list[dict]) -> None:
    """home: (lat_deg, lon_deg, alt_m AMSL); items: 1.. as MISSION_ITEM_INT fields."""
    from quad_sitl.params.files import atomic_write_text
    rows = [HEADER]
    h = dict(frame=0, command=16, current=1, autocontinue=1, param1=0.0, param2=0.0, param3=0.0, param4=0.0,
             x=int(round(home[0] * 1e7)), y=int(round(home[1] * 1e7)), z=float(home[2]))
    for seq, it in enumerate([h] + list(items)):
        scale = 1.0 / xy_scale(int(it["frame"]), int(it["command"]))
        vals = [seq, int(it["current"]) if seq == 0 else 0, int(it["frame"]), int(it["command"])]
        vals += [f"{float(it[k]):.8f}" for k in ("param1", "param2", "param3", "param4")]
        vals += [f"{it['x'] * scale:.8f}", f"{it['y'] * scale:.8f}", f"{float(it['z']):.6f}", int(it["autocontinue"])]
        rows.append("\t".join(str(v) for v in vals))
    atomic_write_text(Path(path), "\n".join(rows) + "\n")
