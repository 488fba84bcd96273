"""Terrain following (AP_Terrain). quad_sitl keeps no terrain database: TERRAIN_ENABLE is
published with the only value it can honour, 0, so ground stations see terrain as off (as
4.5.7 with TERRAIN_ENABLE 0: no TERRAIN_REQUEST, no TERRAIN capability); link/protocols/terrain.py
answers TERRAIN_CHECK with "no terrain"."""

from mavlink_defs.params.param import Param as P

GROUP = "Terrain (TERRAIN_)"

PARAMS = (
    P("TERRAIN_ENABLE", "INT8", 0, 0, 0, "", "terrain data: 0 = off (no terrain database is kept, so only 0)"),
)
