"""AUTOPILOT_VERSION and the banner (GCS_Common.cpp send_autopilot_version / send_banner).

The commands unit calls ``send_autopilot_version(link)`` for MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
and ``send_banner(link)`` for MAV_CMD_DO_SEND_BANNER; REQUEST_MESSAGE(148) goes through the
scheduler builder registered here; the legacy AUTOPILOT_VERSION_REQUEST message is handled here.

Capabilities as ArduCopter 4.5 SITL without terrain: MISSION_FLOAT | PARAM_FLOAT | MISSION_INT |
COMMAND_INT | SET_ATTITUDE_TARGET | SET_POSITION_TARGET_LOCAL_NED | SET_POSITION_TARGET_GLOBAL_INT |
FLIGHT_TERMINATION | COMPASS_CALIBRATION | MISSION_FENCE | MISSION_RALLY, + MAVLINK2 on a
MAVLink2 link, + FTP when an ``ftp`` unit is loaded (Mission Planner and MAVProxy only try MAVFTP
when the bit is set, so it must not be advertised without a server behind it).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from quad_sitl import FIRMWARE_STRING, __version__
from quad_sitl.link.protocols.base import Protocol

C = mavlink2
BASE_CAPABILITIES = (C.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | C.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                     | C.MAV_PROTOCOL_CAPABILITY_MISSION_INT | C.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                     | C.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                     | C.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                     | C.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                     | C.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION | C.MAV_PROTOCOL_CAPABILITY_COMPASS_CALIBRATION
                     | C.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | C.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
FW_MAJOR, FW_MINOR, FW_PATCH, FW_TYPE_OFFICIAL = 4, 5, 7, 255
FLIGHT_SW_VERSION = FW_MAJOR << 24 | FW_MINOR << 16 | FW_PATCH << 8 | FW_TYPE_OFFICIAL
GIT_HASH = b"quadsitl"   # flight_custom_version: 8 chars where ArduPilot puts its git hash
UID = int.from_bytes(b"QSITL" + bytes(3), "big")


class Identity(Protocol):
    name = "identity"
    handles = ("AUTOPILOT_VERSION_REQUEST",)

    def __init__(self, server):
        super().__init__(server)
        server.register_message("AUTOPILOT_VERSION", self.build)

    def capabilities(self, link) -> int:
        caps = BASE_CAPABILITIES
        if not link.mavlink1:
            caps |= C.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        if self.server.protocol("ftp") is not None:
            caps |= C.MAV_PROTOCOL_CAPABILITY_FTP
        return caps

    def build(self, link):
        return link.mav.autopilot_version_encode(
            self.capabilities(link), FLIGHT_SW_VERSION, 0, 0, 0, list(GIT_HASH), [0] * 8, [0] * 8,
            0, 0, UID + (self.server.sysid & 0xFF))

    def send_autopilot_version(self, link) -> bool:
        return self.server.send(link, self.build(link))

    def handle(self, link, msg) -> None:
        self.send_autopilot_version(link)

    def banner_lines(self) -> list[str]:
        sim = self.server.sim
        vehicle = sim.vehicle
        frame = "Frame: QUAD/X" if getattr(vehicle, "frame", "quad_x") == "quad_x" else "Frame: QUAD/PLUS"
        return [FIRMWARE_STRING, f"quad_sitl {__version__} lockstep SITL, seed {getattr(sim, 'seed', 0)}",
                f"Vehicle: {getattr(vehicle, 'name', '?')}", frame]

    def send_banner(self, link=None) -> None:
        for line in self.banner_lines():
            self.server.statustext(C.MAV_SEVERITY_INFO, line, link)
