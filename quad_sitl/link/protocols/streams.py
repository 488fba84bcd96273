"""Telemetry streams: REQUEST_DATA_STREAM, SRn_ params, SET_MESSAGE_INTERVAL, REQUEST_MESSAGE.

Each link has a rate per stream group (mavlink_defs/streams.py), initialised from its channel's
``SRn_*`` params (Copter default 0: silent). REQUEST_DATA_STREAM (one group, or ALL = every group
but PARAMS) sets the link's rate and mirrors it into ``SRn_*`` without saving, as Copter does
(it also clears SET_MESSAGE_INTERVAL overrides of those messages, as set_ap_message_interval
does). A PARAM_SET of an ``SRn_*`` param re-rates the links of that channel.

For the commands unit: ``set_message_interval(link, msg_id, interval_us) -> MAV_RESULT``
(MAV_CMD_SET_MESSAGE_INTERVAL: 0 = back to default, -1 = stop), ``send_message_now(link,
msg_id, param2=0) -> MAV_RESULT`` (MAV_CMD_REQUEST_MESSAGE), ``message_interval(link, msg_id)``
and ``send_message_interval(link, msg_id)`` (MAV_CMD_GET_MESSAGE_INTERVAL). Everything is
scheduled in sim time by the server and sent from its tick.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_defs.streams import ALL_EXCEPT_PARAMS, BY_ID, MAV_DATA_STREAM_ALL, STREAMS, sr_param
from quad_sitl.link.protocols.base import Protocol
from quad_sitl.link.scheduler import msg_id as to_msg_id
from quad_sitl.link.telemetry import Telemetry
from quad_sitl.link.vehicle_state import home, home_set

R = mavlink2
MAX_INTERVAL_US = 60_000_000
HOME_CHECK_US = 100_000          # home (re)set is noticed within 0.1 s of sim time
_SR_INDEX = {sr_param(ch, s): (ch, s) for ch in range(7) for s in STREAMS}


class Streams(Protocol):
    name = "streams"
    handles = ("REQUEST_DATA_STREAM",)

    def __init__(self, server):
        super().__init__(server)
        self.telemetry = Telemetry(server)
        for name, builder in self.telemetry.builders().items():
            server.register_message(name, builder)
        self._ids = {s.name: tuple(i for i in (to_msg_id(m) for m in s.messages) if i is not None) for s in STREAMS}
        self._mirroring = False
        self._home_seen = None
        self._home_check_at = 0
        sub = getattr(server.params, "subscribe", None)
        self._unsubscribe = sub(self._on_param) if callable(sub) else None

    def close(self) -> None:
        if self._unsubscribe:
            self._unsubscribe()
            self._unsubscribe = None

    # --- per link state ---------------------------------------------------------------------
    def _state(self, link) -> dict:
        st = link.data.get(self.name)
        if st is None:
            st = link.data[self.name] = {"rates": {}, "overrides": {}}
        return st

    def on_link(self, link) -> None:
        st = self._state(link)
        for s in STREAMS:
            try:
                hz = float(self.server.params.get(sr_param(link.channel, s)))
            except Exception:
                hz = 0.0
            st["rates"][s.name] = hz
            self._apply(link, s)

    @property
    def mirroring(self) -> bool:
        """A REQUEST_DATA_STREAM is being mirrored into SRn_ (unsaved; no PARAM_VALUE for it)."""
        return self._mirroring

    def stream_rate(self, link, stream_name: str) -> float:
        return self._state(link)["rates"].get(stream_name, 0.0)

    def _apply(self, link, stream) -> None:
        st = self._state(link)
        hz = st["rates"].get(stream.name, 0.0)
        iv = int(round(1e6 / hz)) if hz > 0 else 0
        for mid in self._ids[stream.name]:
            if mid not in st["overrides"]:
                self.server.set_interval(link, mid, iv)

    def set_stream_rate(self, link, stream, hz: float, clear_overrides: bool = True) -> None:
        st = self._state(link)
        st["rates"][stream.name] = max(float(hz), 0.0)
        if clear_overrides:
            for mid in self._ids[stream.name]:
                st["overrides"].pop(mid, None)
        self._apply(link, stream)

    # --- REQUEST_DATA_STREAM ----------------------------------------------------------------
    def handle(self, link, msg) -> None:
        if msg.start_stop == 0:
            hz = 0
        elif msg.start_stop == 1:
            hz = msg.req_message_rate
        else:
            return
        if msg.req_stream_id == MAV_DATA_STREAM_ALL:
            streams = ALL_EXCEPT_PARAMS
        elif msg.req_stream_id in BY_ID:
            streams = (BY_ID[msg.req_stream_id],)
        else:
            return
        for s in streams:
            self.set_stream_rate(link, s, hz)
            self._mirror(sr_param(link.channel, s), hz)

    def _mirror(self, name: str, value: float) -> None:
        """Write SRn_ without saving it (Copter does not persist stream rates)."""
        self._mirroring = True
        try:
            self.server.params.set_volatile(name, value)
        except Exception:
            pass            # e.g. a rate above the SRn_ range (50): the link still uses it
        finally:
            self._mirroring = False

    def _on_param(self, name, value) -> None:
        if self._mirroring or name not in _SR_INDEX:
            return
        ch, stream = _SR_INDEX[name]
        for link in self.server.links:
            if min(link.channel, 6) == ch:
                self.set_stream_rate(link, stream, float(value), clear_overrides=False)

    # --- SET_MESSAGE_INTERVAL / REQUEST_MESSAGE helpers ----------------------------------
    def _default_interval(self, link, mid: int) -> int:
        st = self._state(link)
        for s in STREAMS:
            if mid in self._ids[s.name]:
                hz = st["rates"].get(s.name, 0.0)
                return int(round(1e6 / hz)) if hz > 0 else 0
        return self.server.default_interval(mid)

    def set_message_interval(self, link, msg_id: int, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL semantics (handle_command_set_message_interval)."""
        mid = int(msg_id)
        if not self.server.has_message(mid):
            return R.MAV_RESULT_DENIED
        iv = int(interval_us)
        st = self._state(link)
        if iv == 0:
            st["overrides"].pop(mid, None)
            self.server.set_interval(link, mid, self._default_interval(link, mid))
        elif iv == -1:
            st["overrides"][mid] = -1
            self.server.set_interval(link, mid, 0)
        elif iv < -1:
            return R.MAV_RESULT_DENIED
        else:
            iv = min(iv, MAX_INTERVAL_US)
            st["overrides"][mid] = iv
            self.server.set_interval(link, mid, iv)
        return R.MAV_RESULT_ACCEPTED

    def message_interval(self, link, msg_id: int) -> int:
        """MESSAGE_INTERVAL.interval_us: 0 = not available, -1 = disabled, else the interval."""
        mid = int(msg_id)
        if not self.server.has_message(mid):
            return 0
        return self.server.interval(link, mid) or -1

    def send_message_interval(self, link, msg_id: int) -> bool:
        return self.server.send(link, link.mav.message_interval_encode(int(msg_id) & 0xFFFF,
                                                                        self.message_interval(link, msg_id)))

    def send_message_now(self, link, msg_id: int, param2: float = 0) -> int:
        """MAV_CMD_REQUEST_MESSAGE: one message now; FAILED for ids we cannot produce."""
        mid = int(msg_id)
        if mid == R.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            return R.MAV_RESULT_ACCEPTED if self.send_message_interval(link, int(param2)) else R.MAV_RESULT_FAILED
        if not self.server.has_message(mid):
            return R.MAV_RESULT_FAILED
        return R.MAV_RESULT_ACCEPTED if self.server.send_now(link, mid) else R.MAV_RESULT_FAILED

    # --- per tick -----------------------------------------------------------------------
    def update(self, now_us: int) -> None:
        if not self.telemetry.rtc_known:
            self.telemetry.update_rtc(now_us)
        if now_us >= self._home_check_at:
            self._home_check_at = now_us + HOME_CHECK_US
            self._watch_home()

    def _watch_home(self) -> None:
        """HOME_POSITION + GPS_GLOBAL_ORIGIN to every link when home is (re)set, as send_home_all."""
        if not home_set(self.server):
            return
        h = home(self.server)
        if h == self._home_seen:
            return
        self._home_seen = h
        for link in self.server.links:
            for mid in (R.MAVLINK_MSG_ID_HOME_POSITION, R.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN):
                self.server.send_now(link, mid)
