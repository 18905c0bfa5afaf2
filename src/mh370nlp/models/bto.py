"""BTO (burst timing offset) model, its arcs and the distance from a point to an arc (METHOD.md section 3).

BTO = 2 (|s - g| + |s - p|) / c + bias, with s the satellite, g the Perth GES and p the aircraft (ECEF).
Times are s after 2014-03-07T00:00Z, BTO in microseconds, positions in m.  The forward model and
:func:`arc_distance_m` run in both backends; :func:`arc_longitudes` is a numeric root search.
"""

from __future__ import annotations

import numpy as np

from ..core import ops
from ..core.constants import BTO_BIAS_US, C_M_S, GES_ECEF_M
from . import geodesy
from .satellite import Ephemeris, resolve


def round_trip_path_m(t_s, p_ecef, *, eph: Ephemeris | str | None = None, ges=GES_ECEF_M):
    """Round-trip path GES -> satellite -> aircraft -> satellite -> GES (m): 2 (|s - g| + |s - p|)."""
    s = resolve(eph).position(t_s)
    return 2.0 * (ops.norm(ops.sub(s, ges)) + ops.norm(ops.sub(s, p_ecef)))


def bto_us(t_s, p_ecef, *, bias_us: float = BTO_BIAS_US, eph: Ephemeris | str | None = None, ges=GES_ECEF_M):
    """Predicted BTO (us) of a burst at ``t_s`` from an aircraft at ECEF ``p_ecef`` (m)."""
    return round_trip_path_m(t_s, p_ecef, eph=eph, ges=ges) / C_M_S * 1e6 + bias_us


def bto_us_geodetic(t_s, lat_deg, lon_deg, h_m, **kw):
    """Predicted BTO (us) from a geodetic position."""
    return bto_us(t_s, geodesy.geodetic_to_ecef(lat_deg, lon_deg, h_m), **kw)


def bias_from_calibration_us(bto_measured_us, path_m):
    """The BTO bias (us) implied by a measured BTO and a known round-trip path (m): BTO - path / c."""
    return bto_measured_us - path_m / C_M_S * 1e6


def arc_slant_range_m(t_s, bto_us_value, *, bias_us: float = BTO_BIAS_US, eph=None, ges=GES_ECEF_M):
    """|s - p| (m) on the arc of a BTO: c (BTO - bias) / 2 - |s - g|."""
    s = resolve(eph).position(t_s)
    return C_M_S * (bto_us_value - bias_us) * 1e-6 / 2.0 - ops.norm(ops.sub(s, ges))


def subsatellite_point(t_s, *, eph=None):
    """Geodetic (lat_deg, lon_deg) of the satellite's nadir at ``t_s``."""
    s = resolve(eph).position(t_s)
    lat, lon, _ = geodesy.ecef_to_geodetic_closed(*s)
    return lat, lon


def arc_longitudes(
    t_s: float,
    bto_us_value: float,
    lat_deg: float,
    h_m: float = 0.0,
    *,
    bias_us: float = BTO_BIAS_US,
    eph=None,
    tol_deg: float = 1e-10,
) -> list[float]:
    """Longitudes (deg, in (-180, 180]) where the arc of a BTO crosses the parallel ``lat_deg`` at height
    ``h_m``, sorted west to east.  Empty when the arc does not reach that latitude.  Numeric."""
    from scipy.optimize import brentq  # here, not at the top: a cost to every process (docs/performance.md)

    eph_ = resolve(eph)
    s = eph_.position(float(t_s))
    r_arc = float(arc_slant_range_m(t_s, bto_us_value, bias_us=bias_us, eph=eph_))
    _, lon_sub = subsatellite_point(float(t_s), eph=eph_)

    def f(lon):
        p = geodesy.geodetic_to_ecef(lat_deg, lon, h_m)
        return float(ops.norm(ops.sub(s, p))) - r_arc

    # Range grows monotonically with the longitude offset from the sub-satellite meridian on each side,
    # so a root search on each half-circle finds the (at most) two crossings.
    out = []
    for side in (-1.0, 1.0):
        a, b = float(lon_sub), float(lon_sub) + side * 180.0
        fa, fb = f(a), f(b)
        if fa * fb > 0:
            continue
        root = brentq(f, min(a, b), max(a, b), xtol=tol_deg, rtol=1e-15)
        out.append(((root + 180.0) % 360.0) - 180.0)
    return sorted(out)


def east_of_satellite(lon_deg: float, t_s: float, *, eph=None) -> bool:
    """True when ``lon_deg`` lies east of (or on) the sub-satellite meridian at ``t_s``: the Indian Ocean side of
    the arcs, where the flight ended."""
    _, lon_sub = subsatellite_point(float(t_s), eph=eph)
    return ((lon_deg - float(lon_sub) + 540.0) % 360.0) - 180.0 >= 0.0


def arc_crossing(
    t_s: float,
    bto_us_value: float,
    lat_deg: float,
    h_m: float = 0.0,
    *,
    branch: str = "east",
    bias_us: float = BTO_BIAS_US,
    eph=None,
) -> float | None:
    """The longitude (deg) where the arc of a BTO crosses the parallel ``lat_deg`` on one side of the satellite:
    ``branch="east"`` (the Indian Ocean side) or ``"west"``; None when the arc does not reach that latitude
    there.  Numeric."""
    if branch not in ("east", "west"):
        raise ValueError(f"branch must be 'east' or 'west', not {branch!r}")
    lons = [
        lon
        for lon in arc_longitudes(t_s, bto_us_value, lat_deg, h_m, bias_us=bias_us, eph=eph)
        if east_of_satellite(lon, t_s, eph=eph) == (branch == "east")
    ]
    return (lons[-1] if branch == "east" else lons[0]) if lons else None


def arc_distance_m(
    t_s,
    bto_us_value,
    lat_deg,
    lon_deg,
    h_m,
    *,
    bias_us: float = BTO_BIAS_US,
    eph=None,
    n_iter: int = 3,
):
    """Signed surface distance (m) from a point to the BTO arc drawn at the point's height: the optimal-search
    paper's d_i, measured on the ellipsoid under the point.  Positive when the point lies beyond the arc
    (farther from the satellite).

    Both backends.  The point walks along the steepest direction of the slant range (the horizontal
    projection of the line of sight) until the range equals the arc's; ``n_iter`` Newton steps with the
    exact local derivative.  That direction is normal to the arc, so the walk ends at the nearest arc point;
    the tests check this against a brute-force geodesic minimisation.  Smooth, no branch: fit for an NLP.
    """
    eph_ = resolve(eph)
    s = eph_.position(t_s)
    r_arc = arc_slant_range_m(t_s, bto_us_value, bias_us=bias_us, eph=eph_)
    p = geodesy.geodetic_to_ecef(lat_deg, lon_deg, h_m)
    los = ops.sub(s, p)
    e, n, _ = geodesy.ecef_to_enu_vector(los, lat_deg, lon_deg)
    bearing = ops.arctan2(e, n) * (180.0 / np.pi)  # toward the sub-satellite side, deg
    x = 0.0 * lat_deg  # metres walked toward the satellite
    lat, lon = lat_deg, lon_deg
    for _ in range(n_iter):
        los = ops.sub(s, geodesy.geodetic_to_ecef(lat, lon, h_m))
        rng = ops.norm(los)
        e, n, _ = geodesy.ecef_to_enu_vector(los, lat, lon)
        # -d(range)/dx (m/m); x is measured on the ellipsoid's surface, the point flies at height h
        slope = ops.sqrt(e * e + n * n) / rng * (1.0 + h_m / geodesy.meridian_radius_m(lat))
        x = x + (rng - r_arc) / slope
        lat, lon = geodesy.rhumb_step(lat_deg, lon_deg, 0.0, bearing, x)
    return x


def epsilon(d, axis: int | None = None):
    """The optimal-search paper's inconsistency epsilon = sqrt(sum d_i^2) of the arc distances d_i (in the unit
    of ``d``).  ``d``: a sequence of distances, one per fitted arc (numbers, NumPy arrays broadcast together, or
    CasADi scalars); or with ``axis`` an array whose ``axis`` runs over the arcs (e.g. ``(n, arcs)``, ``axis=-1``).
    Both backends."""
    if axis is not None:
        a = np.asarray(d, dtype=float)
        return np.sqrt(np.sum(a * a, axis=axis))
    total = 0.0
    for v in d:
        total = total + v * v
    return ops.sqrt(total)
