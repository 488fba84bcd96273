"""HEARTBEAT: ours at 1 Hz on every link (ArduCopter GCS_MAVLINK_Copter::base_mode and
vehicle_system_status), and a record of every peer heartbeat.

base_mode = CUSTOM_MODE_ENABLED | STABILIZE_ENABLED | MANUAL_INPUT_ENABLED (81), + GUIDED_ENABLED
while the horizontal position controller runs, + SAFETY_ARMED when armed (209 / 217);
custom_mode = the ArduCopter mode number; system_status CRITICAL on any failsafe, else STANDBY
when landed, else ACTIVE (BOOT while the FC says it is not initialised).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavlink_defs.streams import DEFAULT_INTERVALS_US
from quad_sitl.link.protocols.base import Protocol
from quad_sitl.link.vehicle_state import fc_failsafe, fc_position_control

BASE = (mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink2.MAV_MODE_FLAG_STABILIZE_ENABLED
        | mavlink2.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)


class Heartbeat(Protocol):
    name = "heartbeat"
    handles = ("HEARTBEAT",)

    def __init__(self, server):
        super().__init__(server)
        self.peers: dict = {}   # (sysid, compid) -> (link name, MAV_TYPE, MAV_AUTOPILOT, last sim us)
        server.register_message("HEARTBEAT", self.build, DEFAULT_INTERVALS_US["HEARTBEAT"])

    def handle(self, link, msg) -> None:
        # the server already set link.sysid/compid/peer_type/last_heartbeat_us
        self.peers[(msg.get_srcSystem(), msg.get_srcComponent())] = (link.name, msg.type, msg.autopilot,
                                                                    self.server.time_us)

    @staticmethod
    def base_mode(fc) -> int:
        mode = BASE
        if fc_position_control(fc):
            mode |= mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
        if getattr(fc, "armed", False):
            mode |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        return mode

    @staticmethod
    def system_status(fc) -> int:
        if fc_failsafe(fc):
            return mavlink2.MAV_STATE_CRITICAL
        if getattr(fc, "land_complete", True):
            return mavlink2.MAV_STATE_STANDBY
        if getattr(fc, "initialised", True) is False:
            return mavlink2.MAV_STATE_BOOT
        return mavlink2.MAV_STATE_ACTIVE

    def build(self, link):
        fc = self.server.fc
        # ArduPilot stamps last_heartbeat_time where it sends MSG_HEARTBEAT (the log transfer waits on it)
        link.heartbeat_sent_us = self.server.time_us
        return link.mav.heartbeat_encode(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                         self.base_mode(fc), int(getattr(fc, "mode_num", 0)) & 0xFFFFFFFF,
                                         self.system_status(fc), 3)

    def gcs_seen_within(self, now_us: int, window_us: int) -> bool:
        """True if any link heard a heartbeat in the last ``window_us`` (GCS failsafe helper)."""
        return any(l.last_heartbeat_us is not None and now_us - l.last_heartbeat_us <= window_us
                   for l in self.server.links)
