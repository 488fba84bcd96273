"""Latitude/longitude <-> local north/east metres, as ArduPilot's Location (flat earth).

One scaling for the whole package: ArduPilot's LOCATION_SCALING_FACTOR is the metres per
degree of latitude on the WGS-84 equatorial radius, with longitude scaled by cos(latitude).
Good to centimetres over a few kilometres, which is all a field survey or a mission spans.
"""

from __future__ import annotations

import math

EARTH_RADIUS_M = 6378137.0                            # WGS-84 equatorial radius (AP_Common/Location.h)
M_PER_DEG_LAT = EARTH_RADIUS_M * math.pi / 180.0      # 111319.49 m per degree


def m_per_deg_lon(lat_deg: float) -> float:
    return M_PER_DEG_LAT * math.cos(math.radians(lat_deg))


def ne_from_latlon(lat0_deg: float, lon0_deg: float, lat_deg: float, lon_deg: float) -> tuple[float, float]:
    """(north_m, east_m) of a point from the origin (lat0, lon0)."""
    return (lat_deg - lat0_deg) * M_PER_DEG_LAT, (lon_deg - lon0_deg) * m_per_deg_lon(lat0_deg)


def latlon_from_ne(lat0_deg: float, lon0_deg: float, north_m: float, east_m: float) -> tuple[float, float]:
    """The inverse of ``ne_from_latlon``."""
    return lat0_deg + north_m / M_PER_DEG_LAT, lon0_deg + east_m / m_per_deg_lon(lat0_deg)
