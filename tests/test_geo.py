"""quad_sitl.geo: the one lat/lon <-> north/east scaling (ArduPilot's Location, flat earth)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_sitl.geo import DEG_PER_M_LAT, deg_per_m_lon, latlon_from_ne, ne_from_latlon

HOME = (40.3322, -3.7652)          # the thesis survey site


def test_the_scale_is_ardupilots_latlon_to_m():
    # AP_Math/definitions.h LATLON_TO_M: 0.01113195 m per 1e-7 degree (a float)
    assert 1e-7 / DEG_PER_M_LAT == pytest.approx(0.01113195, rel=1e-6)
    lat, lon = latlon_from_ne(*HOME, 1000.0, 0.0)
    assert (lat - HOME[0]) * 1e7 * 0.01113195 == pytest.approx(1000.0, abs=0.01)
    assert lon == HOME[1]
    # east: degrees of longitude are shorter by cos(latitude), 2x at 60 deg
    assert deg_per_m_lon(60.0) == pytest.approx(2.0 * DEG_PER_M_LAT, rel=1e-12)
    assert latlon_from_ne(60.0, 10.0, 0.0, 500.0)[1] - 10.0 == pytest.approx(1000.0 * DEG_PER_M_LAT, rel=1e-12)


@pytest.mark.parametrize("n, e", [(0.0, 0.0), (1234.5, -678.9), (-3000.0, 4000.0)])
def test_round_trip_within_a_micrometre_over_kilometres(n, e):
    lat, lon = latlon_from_ne(*HOME, n, e)
    n2, e2 = ne_from_latlon(*HOME, lat, lon)
    assert abs(n2 - n) < 1e-6 and abs(e2 - e) < 1e-6
    assert math.hypot(n2, e2) == pytest.approx(math.hypot(n, e), abs=1e-6)


def test_arrays_give_the_scalar_results():
    lat = HOME[0] + np.array([0.0, 1e-4, -2e-4])
    lon = HOME[1] + np.array([0.0, 3e-4, 1e-4])
    n, e = ne_from_latlon(HOME[0], HOME[1], lat, lon)
    for i in range(3):
        assert (n[i], e[i]) == ne_from_latlon(HOME[0], HOME[1], float(lat[i]), float(lon[i]))
