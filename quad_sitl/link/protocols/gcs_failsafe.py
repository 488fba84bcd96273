"""GCS failsafe (ArduCopter events.cpp failsafe_gcs_check / failsafe_gcs_on_event).

Armed, with FS_GCS_ENABLE set and the ground station (sysid SYSID_MYGCS) seen at least once,
nothing from it for FS_GCS_TIMEOUT seconds (sim time) triggers it. What counts as the ground
station being seen, as GCS_MAVLINK's sysid_myggcs_seen: a HEARTBEAT, an RC_CHANNELS_OVERRIDE
or a MANUAL_CONTROL from that sysid (a joystick-only GCS keeps the link alive). It sends STATUSTEXT
"GCS Failsafe", ``fc.failsafe_gcs`` set (HEARTBEAT system_status CRITICAL), then disarm when
landed, else the FS_GCS_ENABLE action: 1, 2, 3, 6 -> RTL; 4, 5, 7 -> LAND (SmartRTL and
Brake are not emulated; RTL falls back to LAND when the mode is refused, as ArduPilot's
set_mode_RTL_or_land_with_pause). The next message of those clears it ("GCS Failsafe Cleared"); the
mode is not changed back.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_defs import modes as M
from quad_sitl.link.protocols.base import Protocol

RTL_ACTIONS = (1, 2, 3, 6)
CHECK_EVERY_TICKS = 40           # 10 Hz


class GcsFailsafe(Protocol):
    name = "gcs_failsafe"
    handles = ("HEARTBEAT", "RC_CHANNELS_OVERRIDE", "MANUAL_CONTROL")

    def __init__(self, server):
        super().__init__(server)
        self.last_heartbeat_us = None
        self.active = False
        self.triggers = 0
        self._ticks = 0

    def handle(self, link, msg) -> None:
        try:
            mygcs = int(self.server.params.get("SYSID_MYGCS"))
        except Exception:
            mygcs = 255
        if msg.get_srcSystem() == mygcs:
            self.last_heartbeat_us = self.server.time_us

    def update(self, now_us: int) -> None:
        self._ticks += 1
        if self._ticks % CHECK_EVERY_TICKS or self.last_heartbeat_us is None:
            return
        p, fc = self.server.params, self.server.fc
        enable = int(p.get("FS_GCS_ENABLE"))
        lost = now_us - self.last_heartbeat_us > float(p.get("FS_GCS_TIMEOUT")) * 1e6
        if self.active and not lost:
            self._set(False)
            self.server.statustext(mavlink2.MAV_SEVERITY_WARNING, "GCS Failsafe Cleared")
        elif not self.active and lost and enable and fc.armed:
            self._trigger(fc, enable)

    def _set(self, on: bool) -> None:
        self.active = on
        try:
            self.server.fc.failsafe_gcs = on
        except AttributeError:
            pass

    def _trigger(self, fc, action: int) -> None:
        self.triggers += 1
        self._set(True)
        self.server.statustext(mavlink2.MAV_SEVERITY_CRITICAL, "GCS Failsafe")
        if fc.land_complete:
            fc.disarm(force=True, reason="gcs_failsafe")
            return
        if action in RTL_ACTIONS and fc.set_mode(M.RTL, reason="gcs_failsafe")[0]:
            return
        fc.set_mode(M.LAND, reason="gcs_failsafe")

    def close(self) -> None:
        if self.active:
            self._set(False)
