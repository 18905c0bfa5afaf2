"""BFO-only latitude reconstruction of Niels Tas (v0.3, June 2015), METHOD.md section 8.

An estimator of the aircraft's latitude from the BFOs alone, independent of the flight-dynamics NLP.

**D(t).**  Each measured BFO is stripped of the terms that do not depend on the aircraft, every one taken from
the foundation's BFO model (:mod:`mh370nlp.bfo`, Ashton eq. 2)::

    D = BFO - dF_down(t) - (df_sat + df_AFC)(t) - df_bias

which leaves the frequency-compensated Doppler ``D = dF_up + df_comp`` (at zero rate of climb).  Both parts of
the uplink Doppler stay in ``D`` (aircraft and satellite motion): the method's definition of ``D`` needs them.
With ``p`` and ``s`` the aircraft and the satellite measured from the nominal satellite
``Os = (18155, 38063, 0) km`` (ECEF), Tas writes ``D = f / (c |p|) (p . v_s + s . (v_p - v_s))``; that equals
``dF_up + df_comp`` when ``|p - s| = |p|`` (see :func:`tas_doppler_hz` and the ``d_model`` budget term).

**Smooth fit.**  ``D(t)`` is a weighted least-squares polynomial in time through the six values, cubic by default
(``d_fit="poly3"``: four parameters on six points, so it smooths rather than interpolates; the real data leave
residuals of 0.5-3.8 Hz, inside the 7 Hz BFO noise).  ``d_fit="spline"`` is the cubic smoothing spline at the noise
level (:class:`scipy.interpolate.UnivariateSpline`, weights ``1/sigma``, ``s = n``); on the real data it has no
interior knot and is the same cubic.  ``"poly1"``..``"poly5"`` are offered (``poly5`` interpolates).

**The p_z equation.**  With ``s . v_p ~ s_z v_pz`` (drops ``s_x v_px + s_y v_py``), ``|p| ~ |p(0)|`` and
``(p - s) . v_s ~ (p - s)_x(0) v_sx + (p - s)_y(0) v_sy + (p - s)_z(t) v_sz``::

    p_z v_sz + v_pz s_z = D c |p(0)| / f + s_z v_sz + (s_x(0) - p_x(0)) v_sx + (s_y(0) - p_y(0)) v_sy  =: R(t)

solved for ``v_pz`` and integrated ``p_z(t + dt) = p_z(t) + dt v_pz(t)`` (explicit Euler as in the method, or
classical RK4) from ``t = 0`` at the 19:41 BFO, starting at ``(lat0, lon0)`` at height ``h_m``.  ``f`` is the
L-band uplink carrier, 1646.6525 MHz.  Since ``d(s_z p_z)/dt = s_z v_pz + v_sz p_z``, the equation is exactly
``d(s_z p_z)/dt = R(t)``: an error ``dR`` in the right-hand side moves ``p_z`` by ``(1/s_z(t)) int_0^t dR dt'``
and an error in ``p_z(0)`` grows by ``s_z(0)/s_z(t)``.  METHOD's growth factor ``exp(int v_sz/s_z dt)`` equals
``s_z(t)/s_z(0)`` (the integrating factor); the satellite moves toward the equator all night (``v_sz < 0``), so it
falls from 1 to about 0.33 and errors are *divided* by it, i.e. amplified about threefold by 00:19.

**Height.**  The aircraft is taken at cruise, ``h_m = 10 668 m`` (FL350) by default, the same height for
``p(0)``, for the inversion of ``p_z`` to geodetic latitude (WGS-84, Newton on ``Z = (N(1 - e^2) + h) sin(lat)``)
and for the BTO arcs.  ``v_lat`` is the northward ground speed ``v_pz / cos(lat)`` in knots (negative: south).

**Longitude.**  At each handshake, the eastern crossing of the parallel ``lat(t)`` with the BTO arc
(:func:`mh370nlp.bto.arc_longitudes`).  Where a handshake has no BTO (the 23:14 call) and along the 1-minute
series, the BTO is interpolated in time (PCHIP through the measured BTOs); the handshake rows say which.

**Error budget** (along the reconstructed path, in km^2/s, signed so that the exact equation reads
``p_z v_sz + s_z v_pz = R + sum of the terms``):

* ``ignored``: ``-(s_x v_px + s_y v_py)``, the term dropped (Tas: below about 5);
* ``p0``: ``(c/f) D (|p(t)| - |p(0)|)``, the cost of ``|p| ~ |p(0)|`` (Tas: below about 6);
* ``fixed_ps_xy``: ``[(s - p)_x(t) - (s - p)_x(0)] v_sx + [(s - p)_y(t) - (s - p)_y(0)] v_sy``, the cost of fixing
  ``(p - s)_x,y`` (Tas: below about 5, growing linearly);
* ``d_model``: ``(c/f) |p| (D_Tas - (dF_up + df_comp))``, the difference between Tas's ``D`` and the foundation's
  uplink plus compensation on the same path (``|p - s|`` vs ``|p|``, and ``Os`` vs the AES's nominal satellite).
  Not in Tas's budget; reported separately and included in the band.

``tas_total`` rebuilds Tas's total the way it is stated: the run's largest ``|ignored|`` plus the largest
``|p0|`` plus the running largest ``|fixed_ps_xy|`` (Tas: about 11 at 19:41 rising to about 16 at 00:20).
``total`` is the instantaneous ``sum |term|`` of all four; ``v_pz_err = total / s_z`` (and ``v_pz_rel_err``
relative to ``|v_pz|``).

**Latitude bands.**  ``lat_err`` is ``(int_0^t total dt') / s_z(t)`` converted to latitude, plus the integrator's
truncation error (Richardson: the run repeated at ``dt/2``; about 0.03 deg at 00:11 for Euler at 60 s, nil for
RK4).  ``lat_bias_est`` is the same integral of the *signed* sum: the estimated true-minus-reconstructed latitude
(in the twin experiment it explains about 95 % of the error).  ``lat_err_fit`` is the band of a D(t) error equal to
the fit's RMS residual held all night (it bounds the fit's misfit between the BFOs on noise-free data).
Measurement noise is separate: ``lat_sigma_bfo`` is the 1-sigma latitude spread from independent BFO errors of
``sigma_bfo_hz`` (the handshakes' 7 Hz by default), propagated exactly through the (linear) fit and integration;
``dlat_dbias`` is the sensitivity to the BFO bias (about -2.8 deg per Hz at 00:11: the method's weak point).

Times are s after 2014-03-07T00:00Z inside, ISO 8601 UTC in the results; units are in the names.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import CubicHermiteSpline, PchipInterpolator, UnivariateSpline

from .. import __version__
from ..core.constants import BFO_BIAS_HZ, C_M_S, DEG, F_UP_HZ, KT_M_S, WGS84_A_M, WGS84_B_M, WGS84_E2
from ..core.errors import DomainError, Mh370Error
from ..core.timebase import format_clock, format_utc, parse_utc
from ..models import bfo, bto, geodesy
from ..models.satellite import Ephemeris, ephemeris
from ..results.documents import BFOLAT_KIND, document_text, write_document
from ..results.io import json_safe

SCHEMA_VERSION = "1.0"
KIND = BFOLAT_KIND

OS_TAS_ECEF_M = (18155.0e3, 38063.0e3, 0.0)
"""Tas's origin Os, the nominal satellite, ECEF (m) (METHOD.md section 8)."""

DEFAULT_H_M = 10668.0  # FL350 (35 000 ft), the cruise height used for p(0), the inversion and the arcs, m
DEFAULT_LAT0_DEG = (0.0, 0.4, 0.8)
DEFAULT_LON0_DEG = 94.0
SERIES_STEP_S = 60.0  # the output series' resolution, s
MAX_STEPS = 1_000_000  # refuse a step so small the loop would run for minutes
MIN_SAT_Z_M = 50.0e3  # refuse when |s_z| falls below this: the method divides by s_z

TAS2015_BUDGET_KM2_S = {
    "ignored_max": 5.0,
    "p0_max": 6.0,
    "fixed_ps_xy_max": 5.0,
    "total_start": 11.0,  # 19:41
    "total_end": 16.0,  # 00:20
}
"""The magnitudes Tas (2015) states for his error budget (km^2/s), for comparison only; nothing computes with them."""

D_FITS = ("poly1", "poly2", "poly3", "poly4", "poly5", "spline")
METHODS = ("euler", "rk4")


class BfoLatitudeError(Mh370Error, ValueError):
    """Bad input to the BFO-only latitude method (a latitude outside [-90, 90], a non-positive step, ...)."""


# -------------------------------------------------------------------------------------- inputs
@dataclass(frozen=True)
class Ping:
    """One handshake as the method uses it: a BFO (Hz) and/or a BTO (us) at ``time_s``."""

    name: str
    time_s: float
    bfo_hz: float | None = None
    bto_us: float | None = None
    sigma_bfo_hz: float = 7.0


def default_pings(table=None, *, bfo_select: str = "bfo-only", bto_select: str = "arcs 2-7") -> list[Ping]:
    """The six BFOs of the method (19:41 ... 00:11) and the BTOs of arcs 2-7, merged by name, in time order."""
    from ..inputs.handshakes import load_handshakes

    table = load_handshakes() if table is None else table
    merged: dict[str, dict] = {}
    for h in table.select(bfo_select):
        merged[h.name] = {"name": h.name, "time_s": h.time_s, "bfo_hz": h.bfo_hz, "sigma_bfo_hz": h.sigma_bfo_hz}
    for h in table.select(bto_select):
        if h.bto_us is None:
            continue
        merged.setdefault(h.name, {"name": h.name, "time_s": h.time_s})["bto_us"] = h.bto_us
    return sorted((Ping(**d) for d in merged.values()), key=lambda p: p.time_s)


# ----------------------------------------------------------------------------------------- D(t)
@dataclass(frozen=True)
class DTerms:
    """``D = BFO - dF_down - (df_sat + df_AFC) - df_bias`` at one burst (Hz), every removed term from :mod:`bfo`."""

    time_s: float
    bfo_hz: float
    downlink_hz: float
    sat_afc_hz: float
    bias_hz: float

    @property
    def d_hz(self) -> float:
        return self.bfo_hz - self.downlink_hz - self.sat_afc_hz - self.bias_hz


def d_terms(t_s: float, bfo_hz: float, *, bias_hz: float = BFO_BIAS_HZ, eph=None, sat_afc=bfo.sat_afc_hz) -> DTerms:
    """The frequency-compensated Doppler of one burst and the terms removed to get it (Ashton eq. 2 terms of
    :func:`mh370nlp.bfo.bfo_terms`: ``downlink_hz``, ``sat_afc_hz``, ``bias_hz``)."""
    return DTerms(
        time_s=float(t_s),
        bfo_hz=float(bfo_hz),
        downlink_hz=float(bfo.downlink_doppler_hz(t_s, eph=eph)),
        sat_afc_hz=float(sat_afc(t_s) if callable(sat_afc) else sat_afc),
        bias_hz=float(bias_hz),
    )


def tas_doppler_hz(t_s, p_ecef, v_ecef, *, eph=None, origin=OS_TAS_ECEF_M, f_hz: float = F_UP_HZ):
    """Tas's ``D = f / (c |p|) (p . v_s + s . (v_p - v_s))`` (Hz), p and s measured from ``origin``.  Numeric."""
    eph_ = bfo._eph(eph)
    s_abs, v_s = eph_.state(t_s)
    o = [np.asarray(c, float) for c in origin]
    p = [np.asarray(p_ecef[i], float) - o[i] for i in range(3)]
    s = [np.asarray(s_abs[i], float) - o[i] for i in range(3)]
    vp = [np.asarray(c, float) for c in v_ecef]
    vs = [np.asarray(c, float) for c in v_s]
    pn = np.sqrt(sum(c * c for c in p))
    num = sum(p[i] * vs[i] + s[i] * (vp[i] - vs[i]) for i in range(3))
    return f_hz / (C_M_S * pn) * num


@dataclass(frozen=True)
class DFit:
    """The smooth fit ``D(t)`` (Hz) through the per-burst values; call it with times in s."""

    kind: str
    t0_s: float
    times_s: tuple[float, ...]
    d_hz: tuple[float, ...]
    sigma_hz: tuple[float, ...]
    _fn: Any = field(repr=False, compare=False, default=None)

    def __call__(self, t_s):
        return self._fn((np.asarray(t_s, float) - self.t0_s) / 3600.0)

    @property
    def residuals_hz(self) -> np.ndarray:
        """Fit minus data at the bursts (Hz)."""
        return self(np.array(self.times_s)) - np.array(self.d_hz)

    def describe(self) -> str:
        if self.kind == "spline":
            return "cubic smoothing spline (scipy UnivariateSpline, weights 1/sigma, s = n), t in h after t0"
        return f"weighted least-squares polynomial of degree {self.kind[4:]} in t (h after t0)"


def fit_d(times_s, d_hz, *, kind: str = "poly3", sigma_hz=None, t0_s: float | None = None) -> DFit:
    """The smooth fit through the D values (see the module docstring for the choices)."""
    t = np.asarray(times_s, float)
    d = np.asarray(d_hz, float)
    sig = np.full_like(t, 7.0) if sigma_hz is None else np.asarray(sigma_hz, float) * np.ones_like(t)
    if kind not in D_FITS:
        raise BfoLatitudeError(f"unknown D(t) fit {kind!r}; choose one of {', '.join(D_FITS)}")
    if np.any(~np.isfinite(d)) or np.any(~np.isfinite(t)):
        raise BfoLatitudeError("BFO-derived D values must be finite")
    if np.any(sig <= 0) or np.any(~np.isfinite(sig)):
        raise BfoLatitudeError("BFO sigmas must be positive")
    t0 = float(t[0]) if t0_s is None else float(t0_s)
    x = (t - t0) / 3600.0
    if kind == "spline":
        if len(t) < 4:
            raise BfoLatitudeError(f"the spline D(t) fit needs at least 4 BFOs, got {len(t)}")
        spl = UnivariateSpline(x, d, w=1.0 / sig, k=3, s=float(len(t)))

        def fn(xx):
            return spl(xx)

    else:
        deg = int(kind[4:])
        if len(t) < deg + 1:
            raise BfoLatitudeError(f"a degree-{deg} D(t) fit needs at least {deg + 1} BFOs, got {len(t)}")
        coef = np.polynomial.polynomial.polyfit(x, d, deg, w=1.0 / sig)

        def fn(xx):
            return np.polynomial.polynomial.polyval(xx, coef)

    return DFit(kind, t0, tuple(map(float, t)), tuple(map(float, d)), tuple(map(float, sig)), fn)


# ------------------------------------------------------------------------------------- geodesy
def latitude_from_z(z_m, h_m: float) -> np.ndarray:
    """Geodetic latitude (deg) of ECEF ``Z`` (m) at ellipsoidal height ``h_m``: Newton on
    ``(N (1 - e^2) + h) sin(lat) = Z`` (derivative ``(M + h) cos(lat)``)."""
    z = np.asarray(z_m, float)
    if np.any(np.abs(z) > WGS84_B_M + h_m):
        raise DomainError(f"p_z = {float(np.max(np.abs(z))) / 1e3:.0f} km lies beyond the pole at height {h_m:g} m")
    lat = np.degrees(np.arcsin(np.clip(z / (WGS84_A_M + h_m), -1.0, 1.0)))
    for _ in range(30):
        n = geodesy.prime_vertical_radius_m(lat)
        m = geodesy.meridian_radius_m(lat)
        f = (n * (1.0 - WGS84_E2) + h_m) * np.sin(lat * DEG) - z
        step = f / ((m + h_m) * np.maximum(np.cos(lat * DEG), 1e-12)) / DEG
        lat = np.clip(lat - step, -90.0, 90.0)
        if np.all(np.abs(step) < 1e-12):
            break
    return lat


# ------------------------------------------------------------------------------------ results
@dataclass(frozen=True)
class BfoLatitudeRun:
    """One start latitude: handshake rows, the 1-minute series and the error-budget series (lists of dicts)."""

    lat0_deg: float
    lon0_deg: float
    bfo_bias_hz: float
    h_m: float
    handshakes: list[dict[str, Any]]
    series: list[dict[str, Any]]
    error_budget: list[dict[str, Any]]
    budget_summary: dict[str, Any]

    def handshake(self, name_or_clock: str) -> dict[str, Any]:
        """The handshake row called ``name`` (``arc6``), or the one within 90 s of a clock time (``00:11``)."""
        for h in self.handshakes:
            if h["name"] == name_or_clock:
                return h
        try:
            t = parse_utc(name_or_clock)
        except ValueError:
            t = None
        if t is not None:
            near = [h for h in self.handshakes if abs(parse_utc(h["time_utc"]) - t) <= 90.0]
            if near:
                return min(near, key=lambda h: abs(parse_utc(h["time_utc"]) - t))
        raise KeyError(f"no handshake {name_or_clock!r}; have {', '.join(h['name'] for h in self.handshakes)}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "lat0_deg": self.lat0_deg,
            "lon0_deg": self.lon0_deg,
            "bfo_bias_hz": self.bfo_bias_hz,
            "h_m": self.h_m,
            "handshakes": self.handshakes,
            "series": self.series,
            "error_budget": self.error_budget,
            "budget_summary": self.budget_summary,
        }


@dataclass(frozen=True)
class BfoLatitudeResult:
    """The BFO-only latitude reconstruction for each start latitude; ``to_dict()`` is the JSON document."""

    settings: dict[str, Any]
    d_values: list[dict[str, Any]]
    runs: list[BfoLatitudeRun]
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return json_safe(
            {
                "schema_version": SCHEMA_VERSION,
                "kind": KIND,
                "method": self.settings,
                "d_values": self.d_values,
                "tas2015_budget_km2_s": dict(TAS2015_BUDGET_KM2_S),
                "runs": [r.to_dict() for r in self.runs],
                "warnings": list(self.warnings),
                "software": {"name": "mh370nlp", "version": __version__},
            }
        )

    def to_json(self, indent: int | None = 2) -> str:
        return document_text(self.to_dict(), indent=indent)

    def write(self, path: str | Path) -> Path:
        """Validate against the shipped schema and write atomically."""
        return write_document(path, self.to_dict())

    def __str__(self) -> str:
        return format_table(self)


# ------------------------------------------------------------------------------- the estimator
def _check_inputs(lat0_list, lon0_deg, bfo_bias_hz, dt_s, h_m, method, d_fit):
    if isinstance(lat0_list, str | bytes):
        raise BfoLatitudeError(f"lat0 must be a list of numbers, got {lat0_list!r}")
    try:
        lats = [float(v) for v in lat0_list]
    except (TypeError, ValueError):
        raise BfoLatitudeError(f"lat0 must be a list of numbers, got {lat0_list!r}") from None
    if not lats:
        raise BfoLatitudeError("lat0: give at least one start latitude")
    for name, v in (("lon0", lon0_deg), ("BFO bias", bfo_bias_hz), ("dt", dt_s), ("height", h_m)):
        if isinstance(v, bool) or not isinstance(v, int | float | np.number) or not math.isfinite(float(v)):
            raise BfoLatitudeError(f"{name} must be a finite number, got {v!r}")
    for v in lats:
        if not math.isfinite(v) or not -90.0 <= v <= 90.0:
            raise BfoLatitudeError(f"lat0 {v:g} deg is outside [-90, 90]")
    if not -180.0 <= float(lon0_deg) <= 360.0:
        raise BfoLatitudeError(f"lon0 {float(lon0_deg):g} deg is outside [-180, 360]")
    if not float(dt_s) > 0.0:
        raise BfoLatitudeError(f"dt must be positive, got {float(dt_s):g} s")
    if not -1000.0 <= float(h_m) <= 20000.0:
        raise BfoLatitudeError(f"height {float(h_m):g} m is outside [-1000, 20000] m")
    if method not in METHODS:
        raise BfoLatitudeError(f"unknown integrator {method!r}; choose one of {', '.join(METHODS)}")
    if d_fit not in D_FITS:
        raise BfoLatitudeError(f"unknown D(t) fit {d_fit!r}; choose one of {', '.join(D_FITS)}")
    return lats


def _merge_times(*arrays, tol=1e-6):
    t = np.sort(np.concatenate([np.atleast_1d(np.asarray(a, float)) for a in arrays]))
    keep = np.concatenate([[True], np.diff(t) > tol])
    return t[keep]


def _grid(t0: float, t_end: float, dt: float, nodes) -> np.ndarray:
    """t0 + k dt up to t_end, with ``nodes`` (the handshakes) and t_end inserted: no step exceeds dt."""
    n = int(math.ceil((t_end - t0) / dt - 1e-9))
    return _merge_times(np.minimum(t0 + dt * np.arange(n + 1), t_end), nodes, t_end)


def _integrate(grid, rhs, z0, method):
    """Integrate the linear system dz/dt = a(t) - b(t) z on ``grid``; ``rhs(t) -> (a (len(t), m), b (len(t),))``
    (the columns of ``z`` are independent right-hand sides sharing b).  Returns z and the slope at the nodes."""
    a_n, b_n = rhs(grid)
    if method == "rk4":
        a_m, b_m = rhs(0.5 * (grid[:-1] + grid[1:]))
    z = np.empty_like(a_n)
    z[0] = z0
    for k in range(len(grid) - 1):
        h = grid[k + 1] - grid[k]
        zk = z[k]
        k1 = a_n[k] - b_n[k] * zk
        if method == "euler":
            z[k + 1] = zk + h * k1
        else:
            k2 = a_m[k] - b_m[k] * (zk + 0.5 * h * k1)
            k3 = a_m[k] - b_m[k] * (zk + 0.5 * h * k2)
            k4 = a_n[k + 1] - b_n[k + 1] * (zk + h * k3)
            z[k + 1] = zk + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z, a_n - b_n[:, None] * z


def _at(grid, z, slope, times):
    """z at ``times``: the node value where a time is a node, cubic Hermite (with the slopes) in between."""
    return CubicHermiteSpline(grid, z, slope, axis=0)(np.asarray(times, float))


def budget_terms_km2_s(t_s, lat_deg, lon_deg, h_m, ve_m_s, vn_m_s, *, d_hz, p0_m, s0_m, eph=None,
                       origin=OS_TAS_ECEF_M) -> dict[str, np.ndarray]:  # fmt: skip
    """The approximation terms of the p_z equation along a path (km^2/s), signed so that the exact equation is
    ``p_z v_sz + s_z v_pz = R + ignored + p0_approx + fixed_ps_xy + d_model + d_fit``.

    ``d_hz`` is the D(t) the right-hand side R uses (the fit); ``p0_m``, ``s0_m`` the aircraft and satellite at
    t = 0, measured from ``origin``.  ``d_fit`` = ``(c/f) |p| (dF_up + df_comp - d_hz)`` is the fit's misfit to the
    path's own compensated Doppler (known only for a known path; zero when the fit is exact).  Also returns
    ``u_hz`` (the foundation's dF_up + df_comp on the path), ``d_tas_hz`` and ``s_z_m``."""
    eph_ = bfo._eph(eph)
    t = np.asarray(t_s, float)
    o = np.asarray(origin, float)
    sa, vs = eph_.state(t)
    s = np.array([np.asarray(sa[i], float) - o[i] for i in range(3)])
    vs = np.array([np.asarray(c, float) for c in vs])
    P = np.array(geodesy.geodetic_to_ecef(lat_deg, lon_deg, h_m), float)
    V = np.array(geodesy.enu_to_ecef_vector(ve_m_s, vn_m_s, 0.0 * np.asarray(ve_m_s), lat_deg, lon_deg), float)
    p = P - o[:, None]
    pn = np.linalg.norm(p, axis=0)
    p0, s0 = np.asarray(p0_m, float), np.asarray(s0_m, float)
    cf = C_M_S / F_UP_HZ
    u_hz = (
        bfo.uplink_aircraft_hz(t, tuple(P), tuple(V), eph=eph_)
        + bfo.uplink_satellite_hz(t, tuple(P), eph=eph_)
        + bfo.compensation_hz(lat_deg, lon_deg, h_m, ve_m_s, vn_m_s)
    )
    d_tas = tas_doppler_hz(t, tuple(P), tuple(V), eph=eph_, origin=tuple(o))
    km2 = 1e-6
    return {
        "ignored": -(s[0] * V[0] + s[1] * V[1]) * km2,
        "p0_approx": cf * np.asarray(d_hz) * (pn - np.linalg.norm(p0)) * km2,
        "fixed_ps_xy": (((s[0] - p[0]) - (s0[0] - p0[0])) * vs[0] + ((s[1] - p[1]) - (s0[1] - p0[1])) * vs[1]) * km2,
        "d_model": cf * pn * (d_tas - u_hz) * km2,
        "d_fit": cf * pn * (u_hz - np.asarray(d_hz)) * km2,
        "u_hz": u_hz,
        "d_tas_hz": d_tas,
        "s_z_m": s[2],
        "p_norm_m": pn,
    }


def bfo_latitude(
    lat0_deg_list: Sequence[float] = DEFAULT_LAT0_DEG,
    lon0_deg: float = DEFAULT_LON0_DEG,
    bfo_bias_hz: float = BFO_BIAS_HZ,
    dt_s: float = 60.0,
    *,
    h_m: float = DEFAULT_H_M,
    method: str = "rk4",
    d_fit: str = "poly3",
    eph: Ephemeris | str = "table4",
    origin_ecef_m: Sequence[float] = OS_TAS_ECEF_M,
    pings: Sequence[Ping] | None = None,
    t_end_s: float | None = None,
    sigma_bfo_hz: float | None = None,
) -> BfoLatitudeResult:
    """Tas's BFO-only latitude reconstruction for each start latitude in ``lat0_deg_list``.

    Args:
        lat0_deg_list: start latitudes at the first BFO (19:41), deg N.
        lon0_deg: start longitude, deg E (fixes p(0) and (p - s)_x,y(0)).
        bfo_bias_hz: the BFO bias removed from every BFO.
        dt_s: integration step (s).  Every handshake is a node; the 1-minute series is read off the nodes (or,
            when dt does not divide 60 s, by cubic Hermite interpolation with the ODE's slopes).
        h_m: the aircraft's ellipsoidal height (m): p(0), the p_z -> latitude inversion and the BTO arcs.
        method: ``"euler"`` (the method's explicit Euler) or ``"rk4"``.
        d_fit: the smooth fit of D(t): ``"poly3"`` (default), ``"poly1"``..``"poly5"`` or ``"spline"``.
        eph: satellite ephemeris, ``"table4"`` (default) or ``"poly"`` (Tas's own).
        origin_ecef_m: Tas's origin Os (m).
        pings: the handshakes (default :func:`default_pings`: six BFOs, BTOs of arcs 2-7).  BFO pings drive D(t);
            BTO pings give the longitudes.  t = 0 is the first BFO.
        t_end_s: end of the integration (default: the last ping, 00:19:29 with the default pings).
        sigma_bfo_hz: the BFO noise for ``lat_sigma_bfo_deg`` (default: each ping's, 7 Hz).

    Raises :class:`BfoLatitudeError` for bad input, :class:`~mh370nlp.errors.DomainError` (or its
    ``EphemerisRangeError``) for times the ephemeris does not cover or a satellite too near the equator plane.
    """
    lats0 = _check_inputs(lat0_deg_list, lon0_deg, bfo_bias_hz, dt_s, h_m, method, d_fit)
    lon0_deg, bfo_bias_hz, dt_s, h_m = float(lon0_deg), float(bfo_bias_hz), float(dt_s), float(h_m)
    eph_ = ephemeris(eph) if isinstance(eph, str) else eph
    origin = np.asarray(origin_ecef_m, float)
    if origin.shape != (3,) or not np.all(np.isfinite(origin)):
        raise BfoLatitudeError("origin must be three finite ECEF coordinates (m)")
    pings = default_pings() if pings is None else sorted(pings, key=lambda p: p.time_s)
    bfo_pings = [p for p in pings if p.bfo_hz is not None]
    bto_pings = [p for p in pings if p.bto_us is not None]
    if len(bfo_pings) < 2:
        raise BfoLatitudeError(f"need at least two BFOs for D(t), got {len(bfo_pings)}")
    warnings_: list[str] = []

    # --- D(t) from each BFO, then the smooth fit
    t0 = bfo_pings[0].time_s
    t_end = float(t_end_s) if t_end_s is not None else max(p.time_s for p in pings)
    if not t_end > t0:
        raise BfoLatitudeError(f"the end time {format_clock(t_end)} is not after the first BFO {format_clock(t0)}")
    eph_.check_time(np.array([t0, t_end]))
    if (t_end - t0) / dt_s > MAX_STEPS:
        raise BfoLatitudeError(f"dt {dt_s:g} s is too small: over {MAX_STEPS} steps from t0 to the end")
    terms = [d_terms(p.time_s, p.bfo_hz, bias_hz=bfo_bias_hz, eph=eph_) for p in bfo_pings]
    t_b = np.array([p.time_s for p in bfo_pings])
    d_b = np.array([d.d_hz for d in terms])
    sig_b = np.array([p.sigma_bfo_hz if sigma_bfo_hz is None else float(sigma_bfo_hz) for p in bfo_pings])
    fit = fit_d(t_b, d_b, kind=d_fit, sigma_hz=sig_b, t0_s=t0)
    rms_resid = float(np.sqrt(np.mean(fit.residuals_hz**2)))
    if t_end > t_b[-1] + 1.0:
        warnings_.append(f"D(t) is extrapolated from the last BFO ({format_clock(t_b[-1])}) to {format_clock(t_end)}")
    d_values = [
        {
            "name": p.name,
            "time_utc": format_utc(p.time_s),
            "bfo_hz": d.bfo_hz,
            "downlink_hz": d.downlink_hz,
            "sat_afc_hz": d.sat_afc_hz,
            "bias_hz": d.bias_hz,
            "d_hz": d.d_hz,
            "d_fit_hz": float(fit(p.time_s)),
            "d_fit_residual_hz": float(fit(p.time_s) - d.d_hz),
            "sigma_bfo_hz": float(s),
        }
        for p, d, s in zip(bfo_pings, terms, sig_b, strict=True)
    ]
    # responses of the fit to +1 Hz at each BFO (the fit is linear in the data for a polynomial; refitting keeps
    # this right for the spline too)
    unit_fits = []
    for i in range(len(t_b)):
        dd = d_b.copy()
        dd[i] += 1.0
        unit_fits.append(fit_d(t_b, dd, kind=d_fit, sigma_hz=sig_b, t0_s=t0))

    # --- BTO(t) for the longitudes: measured at BTO pings, PCHIP in time in between
    bto_fn = None
    if len(bto_pings) == 1:
        b_only = float(bto_pings[0].bto_us)

        def bto_fn(t):
            return np.full_like(np.asarray(t, float), b_only)

    elif bto_pings:
        bto_fn = PchipInterpolator([p.time_s for p in bto_pings], [p.bto_us for p in bto_pings], extrapolate=True)
    else:
        warnings_.append("no BTO given: no longitudes")

    # --- time grids: the integration (dt, and dt/2 for the truncation estimate) and the 1-minute series
    series_t = _merge_times(t0 + SERIES_STEP_S * np.arange(int(math.floor((t_end - t0) / SERIES_STEP_S)) + 1), t_end)
    hs_pings = [p for p in pings if t0 - 1e-6 <= p.time_s <= t_end + 1e-6]
    hs_t = np.array([p.time_s for p in hs_pings])
    grid = _grid(t0, t_end, dt_s, hs_t)
    grid2 = _grid(t0, t_end, 0.5 * dt_s, hs_t)

    def sat(t):
        s_abs, v_s = eph_.state(t)
        s = np.array([np.asarray(s_abs[i], float) - origin[i] for i in range(3)])
        return s, np.array([np.asarray(c, float) for c in v_s])

    sz_min = float(np.min(np.abs(sat(grid2)[0][2])))
    if sz_min < MIN_SAT_Z_M:
        raise DomainError(
            f"the satellite's z offset from Os falls to {sz_min / 1e3:.0f} km between {format_clock(t0)} and "
            f"{format_clock(t_end)}: the BFO-only method divides by s_z and fails there"
        )
    s0 = sat(np.array([t0]))[0][:, 0]
    cf = C_M_S / F_UP_HZ  # m (the uplink wavelength)

    runs = []
    for lat0 in lats0:
        p0 = np.array(geodesy.geodetic_to_ecef(lat0, lon0_deg, h_m), float) - origin
        p0n = float(np.linalg.norm(p0))

        def rhs(t, _p0=p0, _p0n=p0n, sens=True):
            """a(t) columns: the p_z equation, then +1 Hz at each BFO, then +1 Hz of bias; b(t) = v_sz / s_z."""
            s, vs = sat(t)
            r = fit(t) * cf * _p0n + s[2] * vs[2] + (s0[0] - _p0[0]) * vs[0] + (s0[1] - _p0[1]) * vs[1]
            cols = [r]
            if sens:
                d_t = fit(t)
                cols += [(f_i(t) - d_t) * cf * _p0n for f_i in unit_fits]
                cols.append(-np.ones_like(t) * cf * _p0n)
            return np.stack(cols, axis=1) / s[2][:, None], vs[2] / s[2]

        z0 = np.zeros(len(unit_fits) + 2)
        z0[0] = p0[2]
        z, slope = _integrate(grid, rhs, z0, method)
        z2, slope2 = _integrate(grid2, lambda t, _r=rhs: _r(t, sens=False), z0[:1], method)
        order = 1 if method == "euler" else 4
        trunc = (z[:, 0] - _at(grid2, z2, slope2, grid)[:, 0]) * 2**order / (2**order - 1)  # Richardson, m
        runs.append(
            _make_run(
                lat0=lat0,
                lon0=lon0_deg,
                bias=bfo_bias_hz,
                h_m=h_m,
                eph=eph_,
                origin=origin,
                t0=t0,
                grid=grid,
                z=z,
                slope=slope,
                trunc=trunc,
                sig_b=sig_b,
                fit=fit,
                rms_resid=rms_resid,
                series_t=series_t,
                hs_pings=hs_pings,
                bto_fn=bto_fn,
                p0=p0,
                s0=s0,
                warnings_=warnings_,
            )
        )

    settings = {
        "name": "BFO-only latitude (Tas 2015, v0.3)",
        "integrator": method,
        "dt_s": dt_s,
        "series_step_s": SERIES_STEP_S,
        "n_steps": int(len(grid) - 1),
        "d_fit": d_fit,
        "d_fit_description": fit.describe(),
        "d_fit_rms_residual_hz": rms_resid,
        "h_m": h_m,
        "ephemeris": eph_.name,
        "origin_ecef_km": [float(v) / 1e3 for v in origin],
        "f_hz": F_UP_HZ,
        "t0_utc": format_utc(t0),
        "t_end_utc": format_utc(t_end),
        "bfo_bias_hz": bfo_bias_hz,
        "lon0_deg": lon0_deg,
        "lat0_deg": lats0,
    }
    return BfoLatitudeResult(settings, d_values, runs, warnings_)


def _make_run(*, lat0, lon0, bias, h_m, eph, origin, t0, grid, z, slope, trunc, sig_b, fit, rms_resid, series_t,
              hs_pings, bto_fn, p0, s0, warnings_) -> BfoLatitudeRun:  # fmt: skip
    cf = C_M_S / F_UP_HZ

    def latitude_block(zz, sl, tr):
        """Latitude, its rates and the per-node sensitivities from the state columns at some times."""
        lat = latitude_from_z(zz[:, 0] + origin[2], h_m)
        dzdlat = (geodesy.meridian_radius_m(lat) + h_m) * np.cos(lat * DEG) * DEG  # m per deg
        return {
            "lat": lat,
            "pz": zz[:, 0],
            "vpz": sl[:, 0],
            "v_north": sl[:, 0] / np.cos(lat * DEG),
            "sig": np.sqrt(np.sum((zz[:, 1:-1] * sig_b[None, :]) ** 2, axis=1)) / dzdlat,
            "dbias": zz[:, -1] / dzdlat,
            "trunc": np.abs(tr) / dzdlat,
            "dzdlat": dzdlat,
        }

    trunc_spline = CubicHermiteSpline(grid, trunc, np.gradient(trunc, grid))
    ser = latitude_block(_at(grid, z, slope, series_t), _at(grid, slope, np.gradient(slope, grid, axis=0), series_t),
                         trunc_spline(series_t))  # fmt: skip
    i_hs = np.searchsorted(grid, np.array([p.time_s for p in hs_pings]) - 1e-6)
    hsb = latitude_block(z[i_hs], slope[i_hs], trunc[i_hs])

    # longitude along the series from the (interpolated) BTO arcs
    lon_s = np.full(len(series_t), np.nan)
    if bto_fn is not None:
        b_s = bto_fn(series_t)
        for k, t in enumerate(series_t):
            lo = bto.arc_crossing(float(t), float(b_s[k]), float(ser["lat"][k]), h_m, eph=eph)
            lon_s[k] = np.nan if lo is None else lo
    if np.any(np.isnan(lon_s)):
        warnings_.append(f"lat0 {lat0:g}: the BTO arcs miss lat(t) at {int(np.sum(np.isnan(lon_s)))} series times")

    # --- the error budget along the reconstructed path (km^2/s)
    lat_s = ser["lat"]
    lon_u = np.degrees(np.unwrap(np.radians(lon_s))) if not np.any(np.isnan(lon_s)) else lon_s
    dlon_dt = np.gradient(lon_u, series_t) if len(series_t) > 2 else np.zeros_like(lon_s)
    ve = dlon_dt * DEG * (geodesy.prime_vertical_radius_m(lat_s) + h_m) * np.cos(lat_s * DEG)
    d_s = fit(series_t)
    bt = budget_terms_km2_s(series_t, lat_s, lon_s, h_m, ve, ser["v_north"], d_hz=d_s, p0_m=p0, s0_m=s0, eph=eph,
                            origin=tuple(origin))  # fmt: skip
    terms = np.array([bt["ignored"], bt["p0_approx"], bt["fixed_ps_xy"], bt["d_model"]])
    total = np.sum(np.abs(terms), axis=0)
    signed = np.sum(terms, axis=0)
    tas_total = np.nanmax(np.abs(terms[0])) + np.nanmax(np.abs(terms[1])) + np.fmax.accumulate(np.abs(terms[2]))
    fit_band = cf * bt["p_norm_m"] * rms_resid * 1e-6  # km^2/s: the fit's RMS residual held all night
    sz = bt["s_z_m"]
    _, vs = eph.state(series_t)
    vsz = np.asarray(vs[2], float)

    def cumtrapz(y):
        out = np.zeros_like(y)
        out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(series_t))
        return out

    per_deg = sz * ser["dzdlat"]
    lat_err_model = cumtrapz(total * 1e6) / per_deg
    lat_err = lat_err_model + ser["trunc"]
    lat_err_fit = cumtrapz(fit_band * 1e6) / per_deg
    lat_bias = cumtrapz(signed * 1e6) / per_deg
    integrating = np.exp(cumtrapz(vsz / sz))
    v_pz_err = total * 1e6 / np.abs(sz)

    series = [
        {
            "time_utc": format_utc(t),
            "t_rel_s": float(t - t0),
            "lat_deg": float(lat_s[k]),
            "lon_deg": float(lon_s[k]),
            "v_lat_kt": float(ser["v_north"][k] / KT_M_S),
            "lat_err_deg": float(lat_err[k]),
            "lat_err_fit_deg": float(lat_err_fit[k]),
            "lat_sigma_bfo_deg": float(ser["sig"][k]),
            "lat_bias_est_deg": float(lat_bias[k]),
            "p_z_km": float(ser["pz"][k] / 1e3),
            "v_pz_m_s": float(ser["vpz"][k]),
            "d_fit_hz": float(d_s[k]),
        }
        for k, t in enumerate(series_t)
    ]
    budget = [
        {
            "time_utc": format_utc(t),
            "t_rel_s": float(t - t0),
            "s_z_km": float(sz[k] / 1e3),
            "v_sz_m_s": float(vsz[k]),
            "ignored_sxy_vpxy_km2_s": float(terms[0][k]),
            "p0_approx_km2_s": float(terms[1][k]),
            "fixed_ps_xy_km2_s": float(terms[2][k]),
            "d_model_km2_s": float(terms[3][k]),
            "signed_sum_km2_s": float(signed[k]),
            "total_km2_s": float(total[k]),
            "tas_total_km2_s": float(tas_total[k]),
            "d_fit_band_km2_s": float(fit_band[k]),
            "v_pz_err_m_s": float(v_pz_err[k]),
            "v_pz_rel_err": float(v_pz_err[k] / abs(ser["vpz"][k])) if ser["vpz"][k] != 0 else None,
            "tas_v_pz_err_m_s": float(tas_total[k] * 1e6 / abs(sz[k])),
            "growth_integrating_factor": float(integrating[k]),
            "error_growth_factor": float(1.0 / integrating[k]),
        }
        for k, t in enumerate(series_t)
    ]
    summary = {
        "max_abs_ignored_km2_s": float(np.nanmax(np.abs(terms[0]))),
        "max_abs_p0_approx_km2_s": float(np.nanmax(np.abs(terms[1]))),
        "max_abs_fixed_ps_xy_km2_s": float(np.nanmax(np.abs(terms[2]))),
        "max_abs_d_model_km2_s": float(np.nanmax(np.abs(terms[3]))),
        "tas_total_start_km2_s": float(tas_total[0]),
        "tas_total_end_km2_s": float(tas_total[-1]),
        "total_start_km2_s": float(total[0]),
        "total_end_km2_s": float(total[-1]),
        "error_growth_factor_end": float(1.0 / integrating[-1]),
    }

    # --- handshakes: nodes of the grid; the band is read off the series (handshakes fall between its nodes)
    rows = []
    for j, p in enumerate(hs_pings):
        t = float(grid[i_hs[j]])
        if p.bto_us is not None:
            b, src = float(p.bto_us), "measured"
        elif bto_fn is not None:
            b, src = float(bto_fn(t)), "interpolated"
        else:
            b, src = None, None
        lat = float(hsb["lat"][j])
        lon = bto.arc_crossing(t, b, lat, h_m, eph=eph) if b is not None else None
        model = float(np.interp(t, series_t, lat_err_model))
        rows.append(
            {
                "name": p.name,
                "time_utc": format_utc(t),
                "t_rel_s": t - t0,
                "lat_deg": lat,
                "lon_deg": None if lon is None else float(lon),
                "v_lat_kt": float(hsb["v_north"][j] / KT_M_S),
                "lat_err_deg": model + float(hsb["trunc"][j]),
                "lat_trunc_err_deg": float(hsb["trunc"][j]),
                "lat_err_fit_deg": float(np.interp(t, series_t, lat_err_fit)),
                "lat_sigma_bfo_deg": float(hsb["sig"][j]),
                "lat_bias_est_deg": float(np.interp(t, series_t, lat_bias)),
                "dlat_dbias_deg_per_hz": float(hsb["dbias"][j]),
                "p_z_km": float(hsb["pz"][j] / 1e3),
                "bfo_hz": p.bfo_hz,
                "bfo_used": p.bfo_hz is not None,
                "bto_us": b,
                "bto_source": src,
            }
        )
    return BfoLatitudeRun(lat0, lon0, bias, h_m, rows, series, budget, summary)


# ------------------------------------------------------------------------------------ printing
def format_table(res: BfoLatitudeResult) -> str:
    """A readable summary: the D values, then per start latitude the handshake rows and the budget."""
    m = res.settings
    out = [
        f"BFO-only latitude (Tas 2015): bias {m['bfo_bias_hz']:g} Hz, height {m['h_m']:g} m, {m['integrator']} "
        f"dt {m['dt_s']:g} s, D(t) fit {m['d_fit']}, ephemeris {m['ephemeris']}, t0 {m['t0_utc'][11:19]} UTC",
        "D = BFO - dF_down - (df_sat+df_AFC) - bias (Hz):",
        f"  {'handshake':<9} {'UTC':<8} {'BFO':>5} {'down':>7} {'sat+AFC':>7} {'D':>7} {'D fit':>7} {'resid':>6}",
    ]
    for d in res.d_values:
        out.append(
            f"  {d['name']:<9} {d['time_utc'][11:19]:<8} {d['bfo_hz']:>5.0f} {d['downlink_hz']:>7.2f} "
            f"{d['sat_afc_hz']:>7.2f} {d['d_hz']:>7.2f} {d['d_fit_hz']:>7.2f} {d['d_fit_residual_hz']:>6.2f}"
        )
    for r in res.runs:
        b = r.budget_summary
        out += [
            "",
            f"lat0 = {r.lat0_deg:g} deg N, lon0 = {r.lon0_deg:g} deg E",
            f"  {'handshake':<9} {'UTC':<8} {'lat deg':>8} {'lon deg E':>9} {'v_lat kt':>8} {'+-model':>8} "
            f"{'+-fit':>6} {'+-BFO 1s':>8} {'bias est':>8} {'dlat/dbias':>10}",
        ]
        for h in r.handshakes:
            lon = (
                "-"
                if h["lon_deg"] is None
                else f"{h['lon_deg']:.3f}" + ("*" if h["bto_source"] == "interpolated" else "")
            )
            out.append(
                f"  {h['name']:<9} {h['time_utc'][11:19]:<8} {h['lat_deg']:>8.3f} {lon:>9} {h['v_lat_kt']:>8.1f} "
                f"{h['lat_err_deg']:>8.2f} {h['lat_err_fit_deg']:>6.2f} {h['lat_sigma_bfo_deg']:>8.2f} "
                f"{h['lat_bias_est_deg']:>+8.2f} {h['dlat_dbias_deg_per_hz']:>10.3f}"
            )
        out.append(
            f"  budget (km2/s): max |ignored| {b['max_abs_ignored_km2_s']:.2f} (Tas <5), max |p0| "
            f"{b['max_abs_p0_approx_km2_s']:.2f} (<6), max |fixed (p-s)xy| {b['max_abs_fixed_ps_xy_km2_s']:.2f} (<5), "
            f"max |D model| {b['max_abs_d_model_km2_s']:.2f} (not in Tas)"
        )
        out.append(
            f"  Tas-style total {b['tas_total_start_km2_s']:.1f} -> {b['tas_total_end_km2_s']:.1f} km2/s "
            f"(Tas ~11 -> ~16); error growth factor s_z(0)/s_z(t) at the end {b['error_growth_factor_end']:.2f}"
        )
    out.append("")
    out.append(
        "(lon*: on an interpolated BTO.  Bands in deg of latitude: +-model, the computed approximation budget plus "
        "the integrator's truncation; +-fit, a D(t) error of the fit's RMS residual all night; +-BFO 1s, independent "
        "BFO noise of sigma_bfo; bias est, the signed budget's estimate of true minus reconstructed; dlat/dbias, deg "
        "per Hz of BFO bias)"
    )
    for w in res.warnings:
        out.append(f"warning: {w}")
    return "\n".join(out)
