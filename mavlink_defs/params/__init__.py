"""Every emulated ArduCopter 4.x parameter, declared once as data.

``PARAMS`` is the table in wire order (PARAM_VALUE.param_index), grouped by prefix the way
ArduPilot's AP_Param table is; ``BY_NAME`` maps a name to its ``Param``; ``GROUPS`` keeps
the per-module split for documentation. The table is checked at import, so a bad entry
fails loudly before anything runs.
"""

from __future__ import annotations

import math

from mavlink_defs.params import (
    acro, arming, atc, autotune, batt, compass, ek3, fltmode, fs, gps, ins, log, misc, mot, nav, pilot, psc, rc,
    rngfnd, serial, servo, sim, sr, terrain,
)
from mavlink_defs.params.param import INT_RANGE, MAV_TYPE, NAME_MAX, PCK_TYPE, SIZE, Param

# Module order = table order: vehicle first (SYSID_THISMAV is what GCSs look at), SIM_ last.
_MODULES = (misc, pilot, fltmode, fs, nav, acro, autotune, log, arming, rc, atc, psc, mot, ins, compass, gps, ek3,
            batt, rngfnd, terrain, servo, serial, sr, sim)

GROUPS: tuple[tuple[str, tuple[Param, ...]], ...] = tuple((m.GROUP, m.PARAMS) for m in _MODULES)
PARAMS: tuple[Param, ...] = tuple(p for _, group in GROUPS for p in group)
BY_NAME: dict[str, Param] = {p.name: p for p in PARAMS}


def _check(table: tuple[Param, ...]) -> None:
    seen: set[str] = set()
    for p in table:
        where = f"mavlink_defs.params: {p.name!r}"
        if not p.name or len(p.name) > NAME_MAX or not p.name.replace("_", "").isalnum() or p.name != p.name.upper():
            raise ValueError(f"{where}: names are 1..{NAME_MAX} upper-case letters, digits and '_'")
        if p.name in seen:
            raise ValueError(f"{where}: declared twice")
        seen.add(p.name)
        if p.type not in MAV_TYPE:
            raise ValueError(f"{where}: type {p.type!r} is not one of {sorted(MAV_TYPE)}")
        for field in ("default", "lo", "hi"):
            v = getattr(p, field)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{where}: {field} {v!r} is not a finite number")
        if not p.lo <= p.default <= p.hi:
            raise ValueError(f"{where}: default {p.default} outside [{p.lo}, {p.hi}]")
        if p.type in INT_RANGE:
            cmin, cmax = INT_RANGE[p.type]
            if any(float(v) != int(v) for v in (p.default, p.lo, p.hi)):
                raise ValueError(f"{where}: integer parameter needs integer default and range")
            if p.lo < cmin or p.hi > cmax:
                raise ValueError(f"{where}: range exceeds the {p.type} storage range")
        if not p.doc:
            raise ValueError(f"{where}: missing doc")
        if p.enabled_by and p.enabled_by not in seen:
            raise ValueError(f"{where}: enabled_by {p.enabled_by!r} is not declared before it")


_check(PARAMS)


def group(*prefixes: str) -> frozenset[str]:
    """The names of the declared parameters that start with one of ``prefixes``: a consumer's
    parameter group (what it subscribes to). A prefix that matches nothing is an error, so a
    renamed or removed parameter cannot silently drop out of a group."""
    names = frozenset(p.name for p in PARAMS if p.name.startswith(prefixes))
    for prefix in prefixes:
        if not any(n.startswith(prefix) for n in names):
            raise ValueError(f"mavlink_defs.params.group: no parameter starts with {prefix!r}")
    return names

__all__ = ["PARAMS", "BY_NAME", "GROUPS", "group", "Param", "MAV_TYPE", "PCK_TYPE", "SIZE", "INT_RANGE", "NAME_MAX"]
