"""The BFO-only latitude reconstruction itself: :func:`bfo_latitude` (METHOD.md section 8).

From ``D(t)`` (:mod:`.terms`, :mod:`.fit`) the p_z equation (:mod:`.integrate`) is integrated for each start
latitude; the longitudes come from the BTO arcs, the bands from :mod:`.budget`, and the rows of the document
(:mod:`.result`) are built here.

**Longitude.**  At each handshake, the eastern crossing of the parallel ``lat(t)`` with the BTO arc
(:func:`mh370nlp.models.bto.arc_crossing`).  Where a handshake has no BTO (the 23:14 call) and along the 1-minute
series, the BTO is interpolated in time (PCHIP through the measured BTOs); the handshake rows say which.

**Inputs.**  ``inputs="exact"`` (default) computes every term removed from the BFOs at the logged burst times
(about S34.0-S36.7 at 00:11 for lat0 0-0.8 deg N); ``inputs="paper"`` takes Tas's own: the terms as printed in
Ashton et al.'s Table 9 and the paper's list of times, which puts the 23:14 value at 23:11 (:mod:`.terms`).
That gives S32.6-S35.3 (S33-S35 to the degree, the paper's figure); with every time of the list also cut to
the minute (19:41:00, 20:41:00, ...) it would be S32.4-S35.1.

**Truncation.**  The run is repeated at ``dt/2`` and the difference, Richardson-scaled, is the integrator's
truncation error (about 0.03 deg at 00:11 for Euler at 60 s, nil for RK4); it is added to ``lat_err``.

**Noise.**  ``lat_sigma_bfo`` is the 1-sigma latitude spread from independent BFO errors of ``sigma_bfo_hz``
(the handshakes' 7 Hz by default), propagated exactly through the (linear) fit and integration: each BFO's +1 Hz
response is integrated beside ``p_z``; ``dlat_dbias`` is the sensitivity to the BFO bias (about -2.8 deg per Hz at
00:11: the method's weak point).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..core.constants import BFO_BIAS_HZ, C_M_S, DEG, F_UP_HZ, KT_M_S
from ..core.errors import DomainError
from ..core.timebase import format_clock, format_utc
from ..models import bto, geodesy
from ..models.satellite import Ephemeris, ephemeris
from .budget import budget_rows, budget_summary, error_budget
from .fit import D_FITS, DFit, fit_d
from .integrate import METHODS, hermite_at, integrate_linear, latitude_from_z, merge_times, time_grid
from .result import BfoLatitudeResult, BfoLatitudeRun
from .terms import INPUTS, OS_TAS_ECEF_M, BfoLatitudeError, Ping, d_terms, default_pings, paper_d_terms

DEFAULT_H_M = 10668.0  # FL350 (35 000 ft), the cruise height used for p(0), the inversion and the arcs, m
DEFAULT_LAT0_DEG = (0.0, 0.4, 0.8)
DEFAULT_LON0_DEG = 94.0
SERIES_STEP_S = 60.0  # the output series' resolution, s
MAX_STEPS = 1_000_000  # refuse a step so small the loop would run for minutes
MIN_SAT_Z_M = 50.0e3  # refuse when |s_z| falls below this: the method divides by s_z
INPUTS_DESCRIPTION = {
    "exact": "D terms from the package's BFO model (Ashton eq. 2) at the logged burst times",
    "paper": "D terms as printed in Ashton et al. 2015 Table 9 (whole Hz), at the paper's times (23:14 at 23:11)",
}


def _check_inputs(lat0_list, lon0_deg, bfo_bias_hz, dt_s, h_m, method, d_fit, inputs) -> list[float]:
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
    if inputs not in INPUTS:
        raise BfoLatitudeError(f"unknown inputs {inputs!r}; choose one of {', '.join(INPUTS)}")
    return lats


def _d_value_rows(pings: Sequence[Ping], terms, fit: DFit, sig_b) -> list[dict[str, Any]]:
    return [
        {
            "name": p.name,
            "time_utc": format_utc(p.time_s),
            "fit_time_utc": format_utc(d.t_fit_s),
            "bfo_hz": d.bfo_hz,
            "downlink_hz": d.downlink_hz,
            "sat_afc_hz": d.sat_afc_hz,
            "bias_hz": d.bias_hz,
            "d_hz": d.d_hz,
            "d_fit_hz": float(fit(d.t_fit_s)),
            "d_fit_residual_hz": float(fit(d.t_fit_s) - d.d_hz),
            "sigma_bfo_hz": float(s),
        }
        for p, d, s in zip(pings, terms, sig_b, strict=True)
    ]


def _bto_function(bto_pings: Sequence[Ping]) -> Callable | None:
    """BTO(t) for the longitudes: measured at BTO pings, PCHIP in time in between (None without BTOs)."""
    if len(bto_pings) == 1:
        b_only = float(bto_pings[0].bto_us)

        def constant(t):
            return np.full_like(np.asarray(t, float), b_only)

        return constant
    if bto_pings:
        from scipy.interpolate import PchipInterpolator  # here: a cost to every process (docs/performance.md)

        return PchipInterpolator([p.time_s for p in bto_pings], [p.bto_us for p in bto_pings], extrapolate=True)
    return None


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
    inputs: str = "exact",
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
        inputs: ``"exact"`` (default: the terms removed from each BFO computed at its logged time) or
            ``"paper"`` (Tas's: Ashton Table 9's printed terms, the 23:14 value at 23:11); see the module docstring.

    Raises :class:`BfoLatitudeError` for bad input, :class:`~mh370nlp.core.errors.DomainError` (or its
    ``EphemerisRangeError``) for times the ephemeris does not cover or a satellite too near the equator plane.
    """
    lats0 = _check_inputs(lat0_deg_list, lon0_deg, bfo_bias_hz, dt_s, h_m, method, d_fit, inputs)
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
    if inputs == "paper":
        terms = [paper_d_terms(p.time_s, p.bfo_hz, bias_hz=bfo_bias_hz) for p in bfo_pings]
    else:
        terms = [d_terms(p.time_s, p.bfo_hz, bias_hz=bfo_bias_hz, eph=eph_) for p in bfo_pings]
    t_b = np.array([d.t_fit_s for d in terms])
    if len(np.unique(t_b)) < len(t_b):
        raise BfoLatitudeError("two BFOs take the same D-fit time (two pings on one Ashton Table 9 row?)")
    d_b = np.array([d.d_hz for d in terms])
    sig_b = np.array([p.sigma_bfo_hz if sigma_bfo_hz is None else float(sigma_bfo_hz) for p in bfo_pings])
    fit = fit_d(t_b, d_b, kind=d_fit, sigma_hz=sig_b, t0_s=t0)
    rms_resid = float(np.sqrt(np.mean(fit.residuals_hz**2)))
    if t_end > t_b[-1] + 1.0:
        warnings_.append(f"D(t) is extrapolated from the last BFO ({format_clock(t_b[-1])}) to {format_clock(t_end)}")
    d_values = _d_value_rows(bfo_pings, terms, fit, sig_b)
    # responses of the fit to +1 Hz at each BFO (the fit is linear in the data for a polynomial; refitting keeps
    # this right for the spline too)
    unit_fits = []
    for i in range(len(t_b)):
        dd = d_b.copy()
        dd[i] += 1.0
        unit_fits.append(fit_d(t_b, dd, kind=d_fit, sigma_hz=sig_b, t0_s=t0))

    bto_fn = _bto_function(bto_pings)
    if bto_fn is None:
        warnings_.append("no BTO given: no longitudes")

    # --- time grids: the integration (dt, and dt/2 for the truncation estimate) and the 1-minute series
    series_t = merge_times(t0 + SERIES_STEP_S * np.arange(int(math.floor((t_end - t0) / SERIES_STEP_S)) + 1), t_end)
    hs_pings = [p for p in pings if t0 - 1e-6 <= p.time_s <= t_end + 1e-6]
    hs_t = np.array([p.time_s for p in hs_pings])
    grid = time_grid(t0, t_end, dt_s, hs_t)
    grid2 = time_grid(t0, t_end, 0.5 * dt_s, hs_t)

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
        z, slope = integrate_linear(grid, rhs, z0, method)
        z2, slope2 = integrate_linear(grid2, lambda t, _r=rhs: _r(t, sens=False), z0[:1], method)
        order = 1 if method == "euler" else 4
        trunc = (z[:, 0] - hermite_at(grid2, z2, slope2, grid)[:, 0]) * 2**order / (2**order - 1)  # Richardson, m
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
        "inputs": inputs,
        "inputs_description": INPUTS_DESCRIPTION[inputs],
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


def _latitude_block(zz, sl, tr, *, origin, h_m, sig_b) -> dict[str, np.ndarray]:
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


def _series_longitudes(series_t, lat_deg, bto_fn, h_m: float, eph) -> np.ndarray:
    """Longitude along the series from the (interpolated) BTO arcs; NaN where an arc misses the parallel."""
    lon_s = np.full(len(series_t), np.nan)
    if bto_fn is not None:
        b_s = bto_fn(series_t)
        for k, t in enumerate(series_t):
            lo = bto.arc_crossing(float(t), float(b_s[k]), float(lat_deg[k]), h_m, eph=eph)
            lon_s[k] = np.nan if lo is None else lo
    return lon_s


def _make_run(
    *,
    lat0,
    lon0,
    bias,
    h_m,
    eph,
    origin,
    t0,
    grid,
    z,
    slope,
    trunc,
    sig_b,
    fit,
    rms_resid,
    series_t,
    hs_pings,
    bto_fn,
    p0,
    s0,
    warnings_,
) -> BfoLatitudeRun:
    from scipy.interpolate import CubicHermiteSpline  # here: a cost to every process (docs/performance.md)

    trunc_spline = CubicHermiteSpline(grid, trunc, np.gradient(trunc, grid))
    ser = _latitude_block(
        hermite_at(grid, z, slope, series_t),
        hermite_at(grid, slope, np.gradient(slope, grid, axis=0), series_t),
        trunc_spline(series_t),
        origin=origin,
        h_m=h_m,
        sig_b=sig_b,
    )
    i_hs = np.searchsorted(grid, np.array([p.time_s for p in hs_pings]) - 1e-6)
    hsb = _latitude_block(z[i_hs], slope[i_hs], trunc[i_hs], origin=origin, h_m=h_m, sig_b=sig_b)

    lon_s = _series_longitudes(series_t, ser["lat"], bto_fn, h_m, eph)
    if np.any(np.isnan(lon_s)):
        warnings_.append(f"lat0 {lat0:g}: the BTO arcs miss lat(t) at {int(np.sum(np.isnan(lon_s)))} series times")

    d_s = fit(series_t)
    b = error_budget(
        series_t,
        ser["lat"],
        lon_s,
        ser["v_north"],
        ser["dzdlat"],
        h_m=h_m,
        d_hz=d_s,
        rms_resid_hz=rms_resid,
        p0_m=p0,
        s0_m=s0,
        eph=eph,
        origin=origin,
    )
    lat_err = b.lat_err_model_deg + ser["trunc"]
    series = [
        {
            "time_utc": format_utc(t),
            "t_rel_s": float(t - t0),
            "lat_deg": float(ser["lat"][k]),
            "lon_deg": float(lon_s[k]),
            "v_lat_kt": float(ser["v_north"][k] / KT_M_S),
            "lat_err_deg": float(lat_err[k]),
            "lat_err_fit_deg": float(b.lat_err_fit_deg[k]),
            "lat_sigma_bfo_deg": float(ser["sig"][k]),
            "lat_d_model_bias_deg": float(b.lat_d_model_bias_deg[k]),
            "lat_bias_est_deg": float(b.lat_bias_deg[k]),
            "p_z_km": float(ser["pz"][k] / 1e3),
            "v_pz_m_s": float(ser["vpz"][k]),
            "d_fit_hz": float(d_s[k]),
        }
        for k, t in enumerate(series_t)
    ]

    # --- handshakes: nodes of the grid; the band is read off the series (handshakes fall between its nodes)
    rows = []
    for j, p in enumerate(hs_pings):
        t = float(grid[i_hs[j]])
        if p.bto_us is not None:
            bto_us, src = float(p.bto_us), "measured"
        elif bto_fn is not None:
            bto_us, src = float(bto_fn(t)), "interpolated"
        else:
            bto_us, src = None, None
        lat = float(hsb["lat"][j])
        lon = bto.arc_crossing(t, bto_us, lat, h_m, eph=eph) if bto_us is not None else None
        model = float(np.interp(t, series_t, b.lat_err_model_deg))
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
                "lat_err_fit_deg": float(np.interp(t, series_t, b.lat_err_fit_deg)),
                "lat_sigma_bfo_deg": float(hsb["sig"][j]),
                "lat_d_model_bias_deg": float(np.interp(t, series_t, b.lat_d_model_bias_deg)),
                "lat_bias_est_deg": float(np.interp(t, series_t, b.lat_bias_deg)),
                "dlat_dbias_deg_per_hz": float(hsb["dbias"][j]),
                "p_z_km": float(hsb["pz"][j] / 1e3),
                "bfo_hz": p.bfo_hz,
                "bfo_used": p.bfo_hz is not None,
                "bto_us": bto_us,
                "bto_source": src,
            }
        )
    budget = budget_rows(b, ser["vpz"], t0)
    return BfoLatitudeRun(lat0, lon0, bias, h_m, rows, series, budget, budget_summary(b))
