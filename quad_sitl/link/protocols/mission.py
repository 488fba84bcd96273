"""The mission protocol (missions, fences, rallies), as ArduPilot's GCS_MAVLINK / MissionItemProtocol.

* Download: MISSION_REQUEST_LIST(mission_type) -> MISSION_COUNT; MISSION_REQUEST_INT(seq) ->
  MISSION_ITEM_INT (the deprecated MISSION_REQUEST -> MISSION_ITEM). Mission item 0 is always
  home (NAV_WAYPOINT, MAV_FRAME_GLOBAL, AMSL), so an empty mission has count 1; fence and
  rally lists start empty (count 0). A bad seq gets MISSION_ACK INVALID_SEQUENCE.
* Upload: MISSION_COUNT(n) -> MISSION_REQUEST_INT(0..n-1), each answered by a MISSION_ITEM_INT
  (or MISSION_ITEM) -> MISSION_ACK ACCEPTED once all are in (plus "Flight plan received" for a
  mission); then the list is replaced. An item out of order gets MISSION_ACK INVALID_SEQUENCE
  (the upload stays open); a mission item this vehicle cannot fly gets UNSUPPORTED, a latitude /
  longitude out of range INVALID_PARAM5_X / INVALID_PARAM6_Y (quad_sitl.fc.mission.check_item),
  and the upload ends with the stored list untouched. A request is resent after 1 s of silence
  and the upload is cancelled (OPERATION_CANCELLED) when no item came for 8 s, wall clock, as the
  peer is a program in real time. One upload at a time; another GCS is DENIED meanwhile; a
  mission of more than 650 items (home included; fences/rallies MAX_ITEMS) gets NO_SPACE and
  "Only 650 items are supported", as 4.5.7 SITL.
* MISSION_CLEAR_ALL(type, 255 = all) -> MISSION_ACK ACCEPTED. MISSION_SET_CURRENT(seq) and
  MAV_CMD_DO_SET_MISSION_CURRENT (through ``set_current``) -> MISSION_CURRENT to every link.
* The fence list is handed to the flight controller's geofence (``fc.fence.set_items``) whenever
  it changes (upload, clear, load at start), where FENCE_TYPE bit 4 enforces it.
* A MISSION_ITEM(_INT) with ``current`` = 2 outside an upload is a GUIDED goto (MAVProxy's
  ``guided`` command, Mission Planner's "Fly to here"), answered MISSION_ACK.
* While AUTO flies: MISSION_ITEM_REACHED for each reached navigation item, CAMERA_FEEDBACK for
  each camera shot, MISSION_CURRENT whenever the current item changes.

The mission list lives in the flight controller (``fc.mission``, quad_sitl/fc/mission.py), which
AUTO executes; fences and rallies here. Items are MISSION_ITEM_INT fields (x, y degE7 for a
location in a global frame, m x 1e4 in a local one, unscaled param5/6 for commands without a
location) and are saved to ``<state_dir>/missions.json`` when the server has a state dir, off
the tick (quad_sitl.params.saver: debounced like the params, atomic, flushed when the unit
closes and at exit); MIS_OPTIONS bit 0 clears the saved mission at start.
"""

from __future__ import annotations

import json
import math
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_defs import modes as M
from quad_sitl.fc.mission import MAX_COMMANDS, check_item, xy_scale
from quad_sitl.link.protocols.base import Protocol
from quad_sitl.params.saver import DebouncedSaver
from quad_sitl.params.store import SAVE_DELAY_S

C = mavlink2
MAX_ITEMS = 1000
RESEND_S, TIMEOUT_S = 1.0, 8.0
STATE_FILE = "missions.json"
TYPES = (C.MAV_MISSION_TYPE_MISSION, C.MAV_MISSION_TYPE_FENCE, C.MAV_MISSION_TYPE_RALLY)
GLOBAL_FRAMES = {C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_INT,
                 C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, C.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                 C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
FIELDS = ("frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4", "x", "y", "z")


class Mission(Protocol):
    name = "mission"
    handles = ("MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_COUNT",
               "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_ACK")

    def __init__(self, server):
        super().__init__(server)
        self.lists: dict[int, list[dict]] = {t: [] for t in TYPES}   # fence and rally lists
        self.upload: dict | None = None
        self._sent_seq = None                 # MISSION_CURRENT seq last announced
        self.stats = {"downloads": 0, "uploads": 0, "items_sent": 0, "items_received": 0, "errors": 0}
        path = self._path()
        self._saved_lists: dict = {}          # what the saver writes: the lists when last changed
        self._saver = None if path is None else DebouncedSaver(path, self._state_text, SAVE_DELAY_S, "mission-writer")
        self._load()
        self._publish_fence()

    @property
    def mission(self):
        """The FC's stored mission (quad_sitl.fc.mission.Mission): the list of type 0."""
        return self.server.fc.mission

    @property
    def current_seq(self) -> int:
        return self.mission.current_seq

    def _list(self, mtype: int) -> list[dict]:
        return self.mission.items if mtype == C.MAV_MISSION_TYPE_MISSION else self.lists[mtype]

    def _replace(self, mtype: int, items: list[dict]) -> None:
        if mtype == C.MAV_MISSION_TYPE_MISSION:
            self.mission.replace(items)
            params = self.server.params            # MIS_TOTAL: the stored count, home included
            if params.get("MIS_TOTAL") != self.mission.num_commands:
                params.set("MIS_TOTAL", self.mission.num_commands)
        else:
            self.lists[mtype] = items

    # --- what other units read ---------------------------------------------------------------
    @property
    def count(self) -> int:
        """Mission count as MISSION_COUNT reports it (home included)."""
        return self.count_of(C.MAV_MISSION_TYPE_MISSION)

    def count_of(self, mtype: int) -> int:
        if mtype not in TYPES:
            return 0
        return len(self._list(mtype)) + (1 if mtype == C.MAV_MISSION_TYPE_MISSION else 0)

    def items(self, mtype: int = 0) -> list[dict]:
        return list(self._list(mtype)) if mtype in TYPES else []

    def store(self, items: list[dict]) -> None:
        """Replace the stored mission (``quad-sitl run --mission``) and save it."""
        self._replace(C.MAV_MISSION_TYPE_MISSION, items)
        self._save()

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT; in AUTO a stopped or finished mission
        resumes from there."""
        ms, fc = self.mission, self.server.fc
        if not ms.set_current(seq):
            return False
        if fc.mode_num == M.AUTO and ms.state != "running":
            ms.resume()
        self._announce_current()
        return True

    def _announce_current(self) -> None:
        self._sent_seq = self.mission.current_seq
        for link in self.server.links:
            self.server.send_now(link, C.MAVLINK_MSG_ID_MISSION_CURRENT)

    # --- messages ----------------------------------------------------------------------------------
    def handle(self, link, msg) -> None:
        t = msg.get_type()
        mtype = int(getattr(msg, "mission_type", 0) or 0)
        if t == "MISSION_ACK":
            return
        if t == "MISSION_SET_CURRENT":
            self.set_current(int(msg.seq))
            return
        if mtype not in TYPES and not (t == "MISSION_CLEAR_ALL" and mtype == C.MAV_MISSION_TYPE_ALL):
            self._ack(link, msg, C.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if t == "MISSION_REQUEST_LIST":
            self.stats["downloads"] += 1
            self.server.send(link, link.mav.mission_count_encode(msg.get_srcSystem(), msg.get_srcComponent(),
                                                                 self.count_of(mtype), mtype))
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._send_item(link, msg, int(msg.seq), mtype, as_int=t == "MISSION_REQUEST_INT")
        elif t == "MISSION_COUNT":
            self._start_upload(link, msg, int(msg.count), mtype)
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._receive_item(link, msg, mtype, t == "MISSION_ITEM_INT")
        elif t == "MISSION_CLEAR_ALL":
            for mt in (TYPES if mtype == C.MAV_MISSION_TYPE_ALL else (mtype,)):
                self._replace(mt, [])
            self._save()
            self._ack(link, msg, C.MAV_MISSION_ACCEPTED, mtype)

    def _ack(self, link, msg, result: int, mtype: int) -> None:
        self.server.send(link, link.mav.mission_ack_encode(msg.get_srcSystem(), msg.get_srcComponent(),
                                                           int(result), int(mtype) & 0xFF))

    # --- download ----------------------------------------------------------------------------------
    def _item(self, seq: int, mtype: int) -> dict | None:
        if mtype == C.MAV_MISSION_TYPE_MISSION:
            if seq == 0:
                from quad_sitl.link.vehicle_state import home
                lat, lon, alt = home(self.server)
                return dict(frame=C.MAV_FRAME_GLOBAL, command=C.MAV_CMD_NAV_WAYPOINT, current=0, autocontinue=1,
                            param1=0.0, param2=0.0, param3=0.0, param4=0.0, x=int(round(lat * 1e7)),
                            y=int(round(lon * 1e7)), z=float(alt))
            seq -= 1
        items = self._list(mtype)
        return items[seq] if 0 <= seq < len(items) else None

    def _send_item(self, link, msg, seq: int, mtype: int, as_int: bool) -> None:
        it = self._item(seq, mtype)
        if it is None:
            self._ack(link, msg, C.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        ts, tc = msg.get_srcSystem(), msg.get_srcComponent()
        current = 1 if mtype == C.MAV_MISSION_TYPE_MISSION and seq == self.current_seq else 0
        if as_int:
            m = link.mav.mission_item_int_encode(ts, tc, seq, it["frame"], it["command"], current, it["autocontinue"],
                                                 it["param1"], it["param2"], it["param3"], it["param4"],
                                                 it["x"], it["y"], it["z"], mtype)
        else:
            scale = 1.0 / xy_scale(it["frame"], it["command"])
            m = link.mav.mission_item_encode(ts, tc, seq, it["frame"], it["command"], current, it["autocontinue"],
                                             it["param1"], it["param2"], it["param3"], it["param4"],
                                             it["x"] * scale, it["y"] * scale, it["z"], mtype)
        self.stats["items_sent"] += 1
        self.server.send(link, m)

    # --- upload ------------------------------------------------------------------------------------
    def _start_upload(self, link, msg, count: int, mtype: int) -> None:
        up = self.upload
        if up is not None and (up["link"] is not link or up["sysid"] != msg.get_srcSystem()):
            self._ack(link, msg, C.MAV_MISSION_DENIED, mtype)    # another GCS is uploading
            return
        limit = MAX_COMMANDS if mtype == C.MAV_MISSION_TYPE_MISSION else MAX_ITEMS
        if count > limit:
            self._ack(link, msg, C.MAV_MISSION_NO_SPACE, mtype)
            if mtype == C.MAV_MISSION_TYPE_MISSION:
                self.server.statustext(C.MAV_SEVERITY_WARNING, f"Only {limit} items are supported", link)
            return
        if count <= 0:
            self.upload = None
            self._replace(mtype, [])
            self._save()
            self._ack(link, msg, C.MAV_MISSION_ACCEPTED, mtype)
            self._flight_plan_received(link, mtype)
            return
        self.stats["uploads"] += 1
        self.upload = {"link": link, "sysid": msg.get_srcSystem(), "compid": msg.get_srcComponent(),
                       "type": mtype, "count": count, "next": 0, "items": [], "last": time.monotonic(),
                       "heard": time.monotonic()}
        self._request_next()

    def _request_next(self) -> None:
        up = self.upload
        link = up["link"]
        self.server.send(link, link.mav.mission_request_int_encode(up["sysid"], up["compid"], up["next"], up["type"]))
        up["last"] = time.monotonic()

    def _receive_item(self, link, msg, mtype: int, is_int: bool) -> None:
        up = self.upload
        if up is None or up["link"] is not link or up["type"] != mtype:
            if int(msg.current) == 2:
                self._guided_goto(link, msg, mtype, is_int)
            else:
                self._ack(link, msg, C.MAV_MISSION_DENIED, mtype)   # no upload running
            return
        seq = int(msg.seq)
        up["heard"] = time.monotonic()
        if seq != up["next"]:
            if seq > up["next"]:
                self._ack(link, msg, C.MAV_MISSION_INVALID_SEQUENCE, mtype)
            self._request_next()
            return
        item = _fields(msg, is_int)
        result = C.MAV_MISSION_INVALID if item is None else C.MAV_MISSION_ACCEPTED
        if item is not None and mtype == C.MAV_MISSION_TYPE_MISSION and seq > 0:
            result = check_item(item)
        if result != C.MAV_MISSION_ACCEPTED:       # the upload ends; the stored list is kept
            self.stats["errors"] += 1
            self.upload = None
            self._ack(link, msg, result, mtype)
            return
        up["items"].append(item)
        up["next"] += 1
        self.stats["items_received"] += 1
        if up["next"] < up["count"]:
            self._request_next()
            return
        items = up["items"][1:] if mtype == C.MAV_MISSION_TYPE_MISSION else up["items"]
        self._replace(mtype, items)
        self.upload = None
        self._save()
        self._ack(link, msg, C.MAV_MISSION_ACCEPTED, mtype)
        self._flight_plan_received(link, mtype)

    def _flight_plan_received(self, link, mtype: int) -> None:
        if mtype == C.MAV_MISSION_TYPE_MISSION:
            self.server.statustext(C.MAV_SEVERITY_INFO, "Flight plan received", link)

    def _guided_goto(self, link, msg, mtype: int, is_int: bool) -> None:
        item = _fields(msg, is_int)
        fc = self.server.fc
        goto = getattr(getattr(fc, "modes", {}).get(M.GUIDED), "set_destination_global", None)
        ok = item is not None and goto is not None and fc.mode_num == M.GUIDED and item["frame"] in GLOBAL_FRAMES
        if ok:
            alt = item["z"]
            if item["frame"] in (C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT):
                from quad_sitl.link.vehicle_state import home
                alt -= home(self.server)[2]
            ok = goto(fc, item["x"] * 1e-7, item["y"] * 1e-7, alt) is not False
        if not ok:
            self.server.statustext(C.MAV_SEVERITY_WARNING, "Guided goto refused: needs GUIDED mode and a global "
                                   "location", link)
        self._ack(link, msg, C.MAV_MISSION_ACCEPTED if ok else C.MAV_MISSION_ERROR, mtype)

    def update(self, now_us: int) -> None:
        self._mission_progress()
        up = self.upload
        if up is None:
            return
        now = time.monotonic()
        if up["link"].closed or now - up["heard"] > TIMEOUT_S:
            link, self.upload = up["link"], None
            if not link.closed:
                self.server.send(link, link.mav.mission_ack_encode(up["sysid"], up["compid"],
                                                                   C.MAV_MISSION_OPERATION_CANCELLED, up["type"]))
                self.server.statustext(C.MAV_SEVERITY_WARNING, "Mission upload timeout", link)
        elif now - up["last"] > RESEND_S:
            self._request_next()

    def _mission_progress(self) -> None:
        """MISSION_ITEM_REACHED and CAMERA_FEEDBACK for what the FC did; MISSION_CURRENT when the
        current item changed."""
        fc, server = self.server.fc, self.server
        ms = fc.mission
        while ms.reached:
            seq = ms.reached.popleft()
            for link in server.links:
                server.send(link, link.mav.mission_item_reached_encode(seq))
        cam = fc.camera
        while cam.feedback:
            shot = cam.feedback.popleft()
            for link in server.links:
                server.send(link, link.mav.camera_feedback_encode(
                    shot.time_us, 0, 0, shot.image, int(round(shot.lat_deg * 1e7)), int(round(shot.lon_deg * 1e7)),
                    shot.alt_amsl_m, shot.alt_rel_m, shot.roll_deg, shot.pitch_deg, shot.yaw_deg, 0.0,
                    C.CAMERA_FEEDBACK_PHOTO, shot.image))
        if ms.current_seq != self._sent_seq:
            self._announce_current()

    def on_link_closed(self, link) -> None:
        if self.upload is not None and self.upload["link"] is link:
            self.upload = None

    # --- persistence --------------------------------------------------------------------------------
    def _path(self):
        d = getattr(self.server, "state_dir", None)
        if d is None:
            return None
        from pathlib import Path
        return Path(d) / STATE_FILE

    def _publish_fence(self) -> None:
        self.server.fc.fence.set_items(self.lists[C.MAV_MISSION_TYPE_FENCE])

    def _save(self) -> None:
        """The lists changed: hand the fence to the FC, and have them written off the tick."""
        self._publish_fence()
        if self._saver is None:
            return
        self._saved_lists = {str(t): list(self._list(t)) for t in TYPES}   # items are not changed in place
        self._saver.mark()

    def _state_text(self) -> str:
        return json.dumps(self._saved_lists, indent=0)

    def flush(self) -> None:
        """Write the lists now if they changed since the last write."""
        self._write_now(lambda saver: saver.flush())

    def close(self) -> None:
        self._write_now(lambda saver: saver.close())

    def _write_now(self, call) -> None:
        """A write the caller waits for; a failed one is counted, never raised into the link."""
        if self._saver is not None:
            try:
                call(self._saver)
            except OSError:
                self.stats["errors"] += 1

    def _load(self) -> None:
        path = self._path()
        if path is None or not path.exists():
            return
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            for t in TYPES:
                items = data.get(str(t), [])
                if isinstance(items, list) and all(isinstance(i, dict) and set(FIELDS) <= set(i) for i in items):
                    if t == C.MAV_MISSION_TYPE_MISSION and int(self.server.params.get("MIS_OPTIONS")) & 1:
                        items = []                # MIS_OPTIONS bit 0: clear the mission at boot
                    self._replace(t, items[:MAX_ITEMS])
        except (OSError, ValueError, AttributeError):
            self.stats["errors"] += 1


def _fields(msg, is_int: bool) -> dict | None:
    """The item as MISSION_ITEM_INT fields, or None if it has non-finite values."""
    frame = int(msg.frame)
    x, y = msg.x, msg.y
    if not is_int:
        if not (math.isfinite(x) and math.isfinite(y)):
            return None
        scale = xy_scale(frame, int(msg.command))
        x, y = int(round(x * scale)), int(round(y * scale))
        if not (-2**31 <= x < 2**31 and -2**31 <= y < 2**31):
            return None
    item = dict(frame=frame, command=int(msg.command), current=int(msg.current), autocontinue=int(msg.autocontinue),
                param1=float(msg.param1), param2=float(msg.param2), param3=float(msg.param3),
                param4=float(msg.param4), x=int(x), y=int(y), z=float(msg.z))
    if not math.isfinite(item["z"]):
        return None
    for k in ("param1", "param2", "param3", "param4"):      # NaN params are legal in MAVLink (unset)
        if math.isinf(item[k]):
            return None
    return item
