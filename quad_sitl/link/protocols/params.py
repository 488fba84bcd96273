"""The parameter protocol: PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET -> PARAM_VALUE.

As ArduPilot (GCS_Param.cpp), with one deliberate difference for refused sets:

* PARAM_REQUEST_LIST: the banner first (ArduPilot sends it there; here at most once a second
  per link, so a flood of requests costs little), then every parameter in
  store (table) order with ``param_index`` 0..N-1 and ``param_count`` N, paced: at most
  ``PER_TICK`` per 400 Hz tick and only while the link's queue holds less than
  ``QUEUE_SOFT_BYTES`` (a serial link is never flooded). A new request restarts the list.
* PARAM_REQUEST_READ: by index (>= 0) -> that index; by name (index -1) -> ``param_index``
  65535, as ArduPilot echoes the request's -1. Unknown name or index: no reply.
* PARAM_SET: validated by the store first (name, finite value, declared range) and here for
  the type: ``param_type`` must be a MAV_PARAM_TYPE; REAL32/REAL64 is accepted for every
  param (ArduPilot GCSs send C-cast floats), an integer type only for an integer param, and an
  integer param takes only whole values (within 0.01, ArduPilot's rounding). A good set is
  stored (and saved when the store has a state dir) and echoed as PARAM_VALUE with index
  65535 to every link, even when the value did not change. A refused set changes nothing and
  is answered, on the requesting link, with a STATUSTEXT naming the param, the value and the
  range plus a PARAM_VALUE (index 65535) carrying the unchanged value; an unknown name gets
  the STATUSTEXT only (ArduPilot stays silent in all these cases). A Copter 3.2/3.3 name
  (RATE_RLL_P, ...) is converted as ``--defaults`` does and the 4.x params are set and echoed.
* Every change of the store from elsewhere (MAVFTP param.pck upload, hover learning, a
  scenario) is broadcast as PARAM_VALUE (index 65535) too, as ArduPilot's save path does; at
  most ECHO_PER_TICK per tick, the rest on the next ticks (not the unsaved SRn_ mirror of
  REQUEST_DATA_STREAM, which ArduPilot does not announce either).

The flight controller sees a change at once: each component subscribes to its parameter group
(``ParamStore.subscribe_group``) and refreshes its cache when one of them changes.
"""

from __future__ import annotations

import math
import re
import struct

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from quad_sitl.link.protocols.base import Protocol
from quad_sitl.params.store import ParamError

C = mavlink2
INDEX_BY_NAME = 65535            # param_index of a reply to a by-name read and of every set echo
PER_TICK = 40                    # list entries per tick and link (419 params: 11 ticks, 27 ms)
ECHO_PER_TICK = 64               # change broadcasts per tick
QUEUE_SOFT_BYTES = 16384         # do not add list entries while the link has this much queued
BANNER_EVERY_US = 1_000_000      # at most one banner per link and second of requests
TEXTS_PER_TICK = 8               # refusal STATUSTEXTs per tick (the PARAM_VALUE answers are all sent)
FLOAT_TYPES = (C.MAV_PARAM_TYPE_REAL32, C.MAV_PARAM_TYPE_REAL64)
INT_TYPES = tuple(range(C.MAV_PARAM_TYPE_UINT8, C.MAV_PARAM_TYPE_INT64 + 1))
SEV_WARNING, SEV_INFO = C.MAV_SEVERITY_WARNING, C.MAV_SEVERITY_INFO
_PLAUSIBLE_NAME = re.compile(r"[A-Z][A-Z0-9_]{1,15}")


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", float(x)))[0]


def _num(x: float) -> str:
    """Short text of a number: 1500, 0.135, 1e+20, nan."""
    x = float(x)
    if not math.isfinite(x):
        return str(x)
    if x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return f"{_f32(x):.7g}" if abs(x) < 1e15 else f"{x:.3g}"


class Params(Protocol):
    name = "params"
    handles = ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET")

    def __init__(self, server):
        super().__init__(server)
        self._layout = None
        self._sync_layout()
        self._lists: dict = {}          # link -> next index of a running PARAM_REQUEST_LIST
        self._echo: dict = {}           # names to broadcast (insertion-ordered set)
        self._banner_us: dict = {}      # link -> sim time of the last banner sent for a list request
        self._texts = 0                 # refusal STATUSTEXTs this tick
        self.stats = {"lists": 0, "list_sent": 0, "reads": 0, "sets": 0, "rejected": 0, "echoed": 0}
        sub = getattr(server.params, "subscribe", None)
        self._unsubscribe = sub(self._on_change) if callable(sub) else None

    def _sync_layout(self) -> None:
        """The published names, again after an ENABLE showed or hid a group (param_count moves)."""
        store = self.server.params
        layout = getattr(store, "layout_version", 0)
        if layout == self._layout:
            return
        self._layout = layout
        self.names = list(store)
        self._wire = [n.encode("ascii") for n in self.names]
        self._types = [store.mav_type(n) for n in self.names]

    def close(self) -> None:
        if self._unsubscribe:
            self._unsubscribe()
            self._unsubscribe = None

    def on_link_closed(self, link) -> None:
        self._lists.pop(link, None)
        self._banner_us.pop(link, None)

    # --- encoding -------------------------------------------------------------------------
    def encode(self, link, index: int, wire_index: int | None = None):
        """PARAM_VALUE of the param at ``index`` (``wire_index`` replaces it, e.g. 65535)."""
        store = self.server.params
        name = self.names[index]
        return link.mav.param_value_encode(self._wire[index], store.values_as_float(name), self._types[index],
                                           len(self.names), index if wire_index is None else wire_index)

    def send_value(self, link, name: str, wire_index: int = INDEX_BY_NAME) -> bool:
        i = self.server.params.index_of(name)
        if i is None:
            return False
        return self.server.send(link, self.encode(link, i, wire_index))

    def broadcast_value(self, name: str) -> None:
        i = self.server.params.index_of(name)
        if i is None:
            return
        for link in self.server.links:
            self.server.send(link, self.encode(link, i, INDEX_BY_NAME))
        self.stats["echoed"] += 1

    # --- messages ----------------------------------------------------------------------------
    def handle(self, link, msg) -> None:
        self._sync_layout()
        t = msg.get_type()
        if t == "PARAM_REQUEST_LIST":
            self.stats["lists"] += 1
            now = self.server.time_us
            last = self._banner_us.get(link)
            if last is None or now - last >= BANNER_EVERY_US:     # a flood of requests: one banner
                self._banner_us[link] = now
                ident = self.server.protocol("identity")
                if ident is not None:
                    ident.send_banner(link)
            self._lists[link] = 0
        elif t == "PARAM_REQUEST_READ":
            self.stats["reads"] += 1
            self._read(link, msg)
        else:
            self.stats["sets"] += 1
            self._set(link, msg)

    def _read(self, link, msg) -> None:
        store = self.server.params
        if msg.param_index >= 0:
            if store.name_at(msg.param_index) is not None:
                self.server.send(link, self.encode(link, msg.param_index))
            return
        name = _name(msg.param_id)
        if name in store:
            self.send_value(link, name, INDEX_BY_NAME)

    def _set(self, link, msg) -> None:
        store = self.server.params
        name, value, ptype = _name(msg.param_id), float(msg.param_value), int(msg.param_type)
        if name not in store:
            if not self._set_legacy(link, name, value):
                text = f"{name or '?'}={_num(value)}: unknown param"
                hint = _hint(store, name) if self._texts < TEXTS_PER_TICK else ""   # untold: no search
                self._refuse(link, (text + hint) if len(text + hint) <= 50 else text.replace(" param", "") + hint)
            return
        spec = store.spec(name)
        span = f"{_num(spec.lo)}..{_num(spec.hi)}"
        is_int = spec.type != "FLOAT"
        what = f"{name}={_num(value)} refused"
        why = None
        if ptype not in FLOAT_TYPES and not (is_int and ptype in INT_TYPES):
            why = f"{what}: type {ptype}, not {'REAL32' if not is_int else spec.type} {span}"
        elif not math.isfinite(value):
            why = f"{what}, range {span}"
        elif is_int and abs(value - round(value)) > 0.01:
            why = f"{what}: {spec.type} {span}"
        if why is None:
            try:
                old = store.get(name)
                new = store.set(name, value, source=f"PARAM_SET from {link.name}")
            except ParamError:
                why = f"{what}, range {span}"
            else:
                self._echo[name] = None
                if spec.reboot and new != old:
                    self.server.statustext(SEV_INFO, f"{name}={_num(new)}: takes effect after reboot", link)
                return
        if spec.units and len(why) + len(spec.units) < 50 and "range" in why:
            why += " " + spec.units
        self._refuse(link, why)
        self.send_value(link, name, INDEX_BY_NAME)

    def _refuse(self, link, text: str) -> None:
        self.stats["rejected"] += 1
        self._texts += 1
        if self._texts <= TEXTS_PER_TICK:           # a flood of bad sets: the rest go untold
            self.server.statustext(SEV_WARNING, text, link)

    def _set_legacy(self, link, name: str, value: float) -> bool:
        """A Copter 3.2/3.3 name: convert as a --defaults file would and set the 4.x params."""
        try:
            from quad_sitl.params.convert32 import convert_legacy, is_x_frame
            store = self.server.params
            pairs = convert_legacy(name, value, is_x_frame(store.get("FRAME_TYPE")))
        except Exception:
            return False
        if not pairs or not math.isfinite(value):
            return False
        try:
            store.set_many(pairs, source=f"PARAM_SET {name} from {link.name}")
        except ParamError as e:
            bad = _num(e.value) if isinstance(e.value, float) else e.value
            self._refuse(link, f"{name}={_num(value)} (3.2 name) refused: {e.key}={bad}, {e.expected}")
            return True
        for new, _ in pairs:
            self._echo[new] = None
        conv = ", ".join(f"{n} {_num(store.get(n))}" for n, _ in pairs)
        self.server.statustext(SEV_INFO, f"{name} (Copter 3.2) -> {conv}", link)
        return True

    def _on_change(self, name, value) -> None:
        if getattr(self.server.protocol("streams"), "mirroring", False):
            return      # REQUEST_DATA_STREAM's unsaved SRn_ mirror: ArduPilot sends no PARAM_VALUE
        self._echo[name] = None

    # --- per tick ------------------------------------------------------------------------------
    def update(self, now_us: int) -> None:
        self._texts = 0
        self._sync_layout()
        if self._echo:
            n = 0
            for name in list(self._echo):
                if n >= ECHO_PER_TICK:
                    break
                del self._echo[name]
                self.broadcast_value(name)
                n += 1
        if not self._lists:
            return
        count = len(self.names)
        for link in list(self._lists):
            if link.closed:
                del self._lists[link]
                continue
            i = self._lists[link]
            sent = 0
            while i < count and sent < PER_TICK and link.queued_bytes < QUEUE_SOFT_BYTES:
                if not self.server.send(link, self.encode(link, i)):
                    break
                i += 1
                sent += 1
            self.stats["list_sent"] += sent
            if i >= count:
                del self._lists[link]
            else:
                self._lists[link] = i

    def listing(self, link) -> bool:
        """True while a PARAM_REQUEST_LIST is being answered on ``link``."""
        return link in self._lists


def _name(raw) -> str:
    if isinstance(raw, (bytes, bytearray)):
        raw = raw.split(b"\0", 1)[0].decode("ascii", "replace")
    return str(raw).split("\0", 1)[0].strip().upper()


def _hint(store, name: str) -> str:
    """"; NAME?" for a near miss of a param name (difflib, ~1 ms: only for names a user could
    have typed, not for a flood of random bytes)."""
    import difflib
    if not _PLAUSIBLE_NAME.fullmatch(name):
        return ""
    close = difflib.get_close_matches(name, list(store), n=1, cutoff=0.75)
    return f"; {close[0]}?" if close else ""
