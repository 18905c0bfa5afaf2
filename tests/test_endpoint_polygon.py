"""The 7th-arc end-point polygon of a sweep (``search.outputs.tables.endpoint_spread``): the band of half-width
``offset_km`` about the 7th arc, checked against an independent construction of the same band with pyproj's
geodesics (not the package's ``models.geodesy``) and shapely."""

from __future__ import annotations

import numpy as np
import pytest
from pyproj import Geod
from shapely.geometry import Point

from mh370nlp.core.constants import BTO_BIAS_US, T7_S
from mh370nlp.models import bto
from mh370nlp.search.outputs import tables

GEOD = Geod(ellps="WGS84")
ARC7_BTO_US = 18400.0


def arc_lon(lat: float) -> float:
    """The 7th arc at sea level, east of the satellite (the southern branch's longitude)."""
    return float(bto.arc_longitudes(T7_S, ARC7_BTO_US, lat, 0.0)[-1])


def across(lat: float, off_km: float) -> tuple[float, float]:
    """(lat, lon) ``off_km`` from the arc at ``lat``, along the geodesic perpendicular to it (+: east of it)."""
    lon = arc_lon(lat)
    az, _, _ = GEOD.inv(lon, lat, arc_lon(lat + 0.01), lat + 0.01)
    lo, la, _ = GEOD.fwd(lon, lat, az + 90.0, 1000.0 * off_km)
    return la, lo


def end_point_docs(points: list[tuple[float, float]]) -> list[dict]:
    """The keys of a solution document the spread reads."""
    return [
        {
            "success": True,
            "epsilon_km": 5.0 + i,
            "problem": {"ephemeris": "table4", "bto_bias_us": BTO_BIAS_US},
            "parameters": {"ttt_min": 10.0, "tk_deg": 188.0, "mach": 0.84, "fl": 390.0},
            "end_point": {"lat_deg": la, "lon_deg": lo, "time_utc": "2014-03-08T00:28:29.416Z"},
        }
        for i, (la, lo) in enumerate(points)
    ]


@pytest.fixture(scope="module")
def spread():
    offsets = [(-30.0, 40.0), (-32.5, -60.0), (-34.0, 0.0), (-36.0, 85.0), (-38.0, -10.0)]
    points = [across(lat, off) for lat, off in offsets]
    s = tables.endpoint_spread(end_point_docs(points), 25.0)
    s["placed"] = points
    return s


def test_the_polygon_is_valid_counter_clockwise_and_holds_every_end_point(spread):
    poly = spread["polygon"]
    assert poly.is_valid and poly.exterior.is_ccw and len(poly.interiors) == 0
    assert all(poly.contains(Point(lo, la)) for la, lo in spread["placed"])
    assert spread["ring"][0] == spread["ring"][-1] and spread["ring"] == [list(c) for c in poly.exterior.coords]
    # the half-width: the farthest end point (85 km, placed with pyproj) plus the 20 km margin
    assert spread["offset_km"] == pytest.approx(85.0 + tables.DEFAULT_OFFSET_MARGIN_KM, abs=1.0)


def test_every_vertex_lies_offset_km_from_the_arc(spread):
    """The distance of each vertex from the arc, as the least pyproj distance to the arc sampled every 0.01 deg
    of latitude: the offset, to 0.1 % (the sampling's error is under 2 m)."""
    ring = np.array(spread["ring"][:-1])
    lats = np.arange(spread["lat_min_deg"] - 3.0, spread["lat_max_deg"] + 3.0, 0.01)
    lons = np.array([arc_lon(v) for v in lats])
    lon1, lon2 = np.meshgrid(ring[:, 0], lons, indexing="ij")
    lat1, lat2 = np.meshgrid(ring[:, 1], lats, indexing="ij")
    _, _, dist_m = GEOD.inv(lon1.ravel(), lat1.ravel(), lon2.ravel(), lat2.ravel())
    nearest_km = dist_m.reshape(lon1.shape).min(axis=1) / 1000.0
    assert nearest_km == pytest.approx(np.full(len(ring), spread["offset_km"]), rel=1e-3)


@pytest.mark.parametrize("lat", [-37.9, -36.0, -34.0, -32.0, -30.1])
def test_the_band_holds_what_is_within_offset_km_of_the_arc_and_nothing_beyond(spread, lat):
    poly, off = spread["polygon"], spread["offset_km"]
    for side in (1.0, -1.0):
        inside = across(lat, 0.98 * side * off)
        outside = across(lat, 1.02 * side * off)
        assert poly.contains(Point(inside[1], inside[0]))
        assert not poly.contains(Point(outside[1], outside[0]))


def test_the_band_ends_a_margin_beyond_the_end_points_along_the_arc(spread):
    """Along the arc: held within lat_margin_deg beyond the southernmost and the northernmost end point (their
    feet on the arc lie within 0.3 deg of them here), not a degree further than margin plus offset."""
    poly, margin = spread["polygon"], spread["lat_margin_deg"]
    reach_deg = margin + spread["offset_km"] / 111.0 + 1.0
    for lat in (spread["lat_min_deg"] - 0.5 * margin, spread["lat_max_deg"] + 0.5 * margin):
        assert poly.contains(Point(arc_lon(lat), lat))
    for lat in (spread["lat_min_deg"] - reach_deg, spread["lat_max_deg"] + reach_deg):
        assert not poly.contains(Point(arc_lon(lat), lat))
