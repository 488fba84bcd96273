"""TERRAIN_CHECK answered with "no terrain" (AP_Terrain without data).

quad_sitl has no terrain database, so it runs as ArduCopter 4.5.7 does with TERRAIN_ENABLE 0
(the only value the table accepts): no TERRAIN capability bit, no TERRAIN_REQUEST asking the
ground station for grid blocks, no TERRAIN_REPORT in EXTRA3. A ground station's TERRAIN_CHECK
(Mission Planner sends one per waypoint it shows) still gets a TERRAIN_REPORT, as ArduPilot
answers one: spacing 0 and terrain_height 0 say "no data here", pending and loaded 0 blocks.
TERRAIN_DATA is accepted and dropped. docs/ardupilot_differences.md lists what 4.5.7 sends.
"""

from __future__ import annotations

from quad_sitl.link.protocols.base import Protocol


class Terrain(Protocol):
    name = "terrain"
    handles = ("TERRAIN_CHECK", "TERRAIN_DATA")

    def __init__(self, server):
        super().__init__(server)
        self.reports = 0

    def handle(self, link, msg) -> None:
        if msg.get_type() != "TERRAIN_CHECK":
            return                  # grid data for a database we do not keep
        self.server.send(link, link.mav.terrain_report_encode(msg.lat, msg.lon, 0, 0.0, 0.0, 0, 0))
        self.reports += 1
