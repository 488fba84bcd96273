"""Latitude/longitude <-> local north/east metres, as ArduPilot's Location (flat earth).

The one scaling of the whole package (the sensors' GPS, the estimator, telemetry, the logger,
the offboard protocol, the log reader, the survey planner): degrees of latitude per metre on the
WGS-84 equatorial radius, longitude scaled by 1/cos(latitude of the origin). ArduPilot 4.x's
Location uses LATLON_TO_M = 0.01113195 m per 1e-7 degree (AP_Math/definitions.h), the same
radius to its float precision (tests/test_geo.py). Good to centimetres over a few
kilometres, which is all a field survey or a mission spans. The functions take floats or numpy
arrays, and the compiled estimator calls them too (``jit.helper``).
"""

from __future__ import annotations

import math

from quad_sitl import jit

EARTH_RADIUS_M = 6378137.0                               # WGS-84 equatorial radius (WGS84_A)
DEG_PER_M_LAT = 180.0 / (math.pi * EARTH_RADIUS_M)      # 1 / 111319.49 m per degree


@jit.helper
def deg_per_m_lon(lat0_deg):
    """Degrees of longitude per metre east at latitude lat0_deg."""
    return DEG_PER_M_LAT / math.cos(math.radians(lat0_deg))


@jit.helper
def ne_from_latlon(lat0_deg, lon0_deg, lat_deg, lon_deg):
    """(north_m, east_m) of a point from the origin (lat0, lon0)."""
    return (lat_deg - lat0_deg) / DEG_PER_M_LAT, (lon_deg - lon0_deg) / deg_per_m_lon(lat0_deg)


@jit.helper
def latlon_from_ne(lat0_deg, lon0_deg, north_m, east_m):
    """The inverse of ``ne_from_latlon``."""
    return lat0_deg + north_m * DEG_PER_M_LAT, lon0_deg + east_m * deg_per_m_lon(lat0_deg)
