"""The error budget of the BFO-only method along a reconstructed path (METHOD.md section 8), in km^2/s.

Signed so that the exact equation reads ``p_z v_sz + s_z v_pz = R + sum of the terms``.  Three terms make the
symmetric band (their sign changes along a path, or is unknown for the true path), one is a signed bias:

* ``ignored``: ``-(s_x v_px + s_y v_py)``, the term dropped (Tas: below about 5);
* ``p0``: ``(c/f) D (|p(t)| - |p(0)|)``, the cost of ``|p| ~ |p(0)|`` (Tas: below about 6);
* ``fixed_ps_xy``: ``[(s - p)_x(t) - (s - p)_x(0)] v_sx + [(s - p)_y(t) - (s - p)_y(0)] v_sy``, the cost of fixing
  ``(p - s)_x,y`` (Tas: below about 5, growing linearly);
* ``d_model``: ``(c/f) |p| (D_Tas - (dF_up + df_comp))``, the difference between Tas's ``D`` (a first-order form:
  ``|p - s|`` replaced by ``|p|``, and ``Os`` for the AES's nominal satellite) and the foundation's uplink plus
  compensation on the same path.  Not in Tas's budget.  It keeps one sign on a southerly track (down to about
  -7 km^2/s near 23:14), so it is a **bias**, reported with its sign and its effect on latitude, not in the band.

``tas_total`` rebuilds Tas's total the way it is stated: the run's largest ``|ignored|`` plus the largest
``|p0|`` plus the running largest ``|fixed_ps_xy|`` (Tas: about 11 at 19:41 rising to about 16 at 00:20).
``band_total`` is the instantaneous ``sum |term|`` of the three band terms; ``v_pz_err = band_total / s_z`` (and
``v_pz_rel_err`` relative to ``|v_pz|``).

**Latitude.**  ``lat_err`` is ``(int_0^t band_total dt') / s_z(t)`` converted to latitude, plus the integrator's
truncation error (added by the caller): a symmetric +- band.  ``lat_d_model_bias`` is the same integral of the
signed ``d_model``, as the shift it gives the reconstruction (reconstructed minus true; positive: the first-order
``D`` puts the aircraft north of where the exact one would, about +1.5 deg at 00:11).  ``lat_bias_est`` is the
integral of the signed sum of all four terms: the estimated true-minus-reconstructed latitude (in the twin
experiment it explains about 95 % of the error).  ``lat_err_fit`` is the band of a D(t) error equal to the fit's
RMS residual held all night (it bounds the fit's misfit between the BFOs on noise-free data).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.constants import C_M_S, DEG, F_UP_HZ
from ..core.timebase import format_utc
from ..models import bfo, geodesy, satellite
from ..models.satellite import Ephemeris
from .terms import OS_TAS_ECEF_M, tas_doppler_hz

TAS2015_BUDGET_KM2_S = {
    "ignored_max": 5.0,
    "p0_max": 6.0,
    "fixed_ps_xy_max": 5.0,
    "total_start": 11.0,  # 19:41
    "total_end": 16.0,  # 00:20
}
"""The magnitudes Tas (2015) states for his error budget (km^2/s), for comparison only; nothing computes with them."""


def budget_terms_km2_s(
    t_s, lat_deg, lon_deg, h_m, ve_m_s, vn_m_s, *, d_hz, p0_m, s0_m, eph=None, origin=OS_TAS_ECEF_M
) -> dict[str, np.ndarray]:
    """The approximation terms of the p_z equation along a path (km^2/s), signed so that the exact equation is
    ``p_z v_sz + s_z v_pz = R + ignored + p0_approx + fixed_ps_xy + d_model + d_fit``.

    ``d_hz`` is the D(t) the right-hand side R uses (the fit); ``p0_m``, ``s0_m`` the aircraft and satellite at
    t = 0, measured from ``origin``.  ``d_fit`` = ``(c/f) |p| (dF_up + df_comp - d_hz)`` is the fit's misfit to the
    path's own compensated Doppler (known only for a known path; zero when the fit is exact).  Also returns
    ``u_hz`` (the foundation's dF_up + df_comp on the path), ``d_tas_hz`` and ``s_z_m``."""
    eph_ = satellite.resolve(eph)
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


@dataclass(frozen=True)
class ErrorBudget:
    """The budget along a series of times (arrays over the series): the three band terms (km^2/s, rows ignored,
    p0_approx, fixed_ps_xy) and ``d_model`` (km^2/s, signed), the sums, the fit band, the satellite's s_z (m) and
    v_sz (m/s), and the latitudes they imply (deg; the model band without the truncation error, the d_model
    bias as reconstructed minus true)."""

    t_s: np.ndarray
    terms: np.ndarray
    d_model: np.ndarray
    band_total: np.ndarray
    signed: np.ndarray
    tas_total: np.ndarray
    fit_band: np.ndarray
    s_z_m: np.ndarray
    v_sz_m_s: np.ndarray
    lat_err_model_deg: np.ndarray
    lat_err_fit_deg: np.ndarray
    lat_bias_deg: np.ndarray
    lat_d_model_bias_deg: np.ndarray
    integrating: np.ndarray
    v_pz_err_m_s: np.ndarray


def _cumtrapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out


def error_budget(
    t_s,
    lat_deg,
    lon_deg,
    v_north_m_s,
    dz_dlat_m,
    *,
    h_m: float,
    d_hz,
    rms_resid_hz: float,
    p0_m,
    s0_m,
    eph: Ephemeris,
    origin,
) -> ErrorBudget:
    """The budget along the reconstructed path ``(lat_deg, lon_deg)(t_s)``: its east speed from the longitude's
    rate, its north speed ``v_north_m_s``; ``dz_dlat_m`` is ``dp_z/dlat`` (m per deg) along it."""
    lon_u = np.degrees(np.unwrap(np.radians(lon_deg))) if not np.any(np.isnan(lon_deg)) else lon_deg
    dlon_dt = np.gradient(lon_u, t_s) if len(t_s) > 2 else np.zeros_like(lon_deg)
    ve = dlon_dt * DEG * (geodesy.prime_vertical_radius_m(lat_deg) + h_m) * np.cos(lat_deg * DEG)
    bt = budget_terms_km2_s(
        t_s, lat_deg, lon_deg, h_m, ve, v_north_m_s, d_hz=d_hz, p0_m=p0_m, s0_m=s0_m, eph=eph, origin=tuple(origin)
    )
    terms = np.array([bt["ignored"], bt["p0_approx"], bt["fixed_ps_xy"]])
    band_total = np.sum(np.abs(terms), axis=0)
    signed = np.sum(terms, axis=0) + bt["d_model"]
    tas_total = np.nanmax(np.abs(terms[0])) + np.nanmax(np.abs(terms[1])) + np.fmax.accumulate(np.abs(terms[2]))
    fit_band = C_M_S / F_UP_HZ * bt["p_norm_m"] * rms_resid_hz * 1e-6  # km^2/s: the fit's RMS residual all night
    sz = bt["s_z_m"]
    _, vs = eph.state(t_s)
    vsz = np.asarray(vs[2], float)
    per_deg = sz * dz_dlat_m
    return ErrorBudget(
        t_s=t_s,
        terms=terms,
        d_model=bt["d_model"],
        band_total=band_total,
        signed=signed,
        tas_total=tas_total,
        fit_band=fit_band,
        s_z_m=sz,
        v_sz_m_s=vsz,
        lat_err_model_deg=_cumtrapz(band_total * 1e6, t_s) / per_deg,
        lat_err_fit_deg=_cumtrapz(fit_band * 1e6, t_s) / per_deg,
        lat_bias_deg=_cumtrapz(signed * 1e6, t_s) / per_deg,
        lat_d_model_bias_deg=_cumtrapz(-bt["d_model"] * 1e6, t_s) / per_deg,  # the term is true minus model
        integrating=np.exp(_cumtrapz(vsz / sz, t_s)),
        v_pz_err_m_s=band_total * 1e6 / np.abs(sz),
    )


def budget_rows(b: ErrorBudget, v_pz_m_s: np.ndarray, t0_s: float) -> list[dict[str, Any]]:
    """The ``error_budget`` series of the document: one row per series time."""
    return [
        {
            "time_utc": format_utc(t),
            "t_rel_s": float(t - t0_s),
            "s_z_km": float(b.s_z_m[k] / 1e3),
            "v_sz_m_s": float(b.v_sz_m_s[k]),
            "ignored_sxy_vpxy_km2_s": float(b.terms[0][k]),
            "p0_approx_km2_s": float(b.terms[1][k]),
            "fixed_ps_xy_km2_s": float(b.terms[2][k]),
            "band_total_km2_s": float(b.band_total[k]),
            "d_model_bias_km2_s": float(b.d_model[k]),
            "signed_sum_km2_s": float(b.signed[k]),
            "tas_total_km2_s": float(b.tas_total[k]),
            "d_fit_band_km2_s": float(b.fit_band[k]),
            "v_pz_err_m_s": float(b.v_pz_err_m_s[k]),
            "v_pz_rel_err": float(b.v_pz_err_m_s[k] / abs(v_pz_m_s[k])) if v_pz_m_s[k] != 0 else None,
            "tas_v_pz_err_m_s": float(b.tas_total[k] * 1e6 / abs(b.s_z_m[k])),
            "growth_integrating_factor": float(b.integrating[k]),
            "error_growth_factor": float(1.0 / b.integrating[k]),
        }
        for k, t in enumerate(b.t_s)
    ]


def budget_summary(b: ErrorBudget) -> dict[str, float]:
    """The run's largest band terms, the band and Tas's totals at both ends, the d_model bias's signed range and
    its latitude shift at the end, and the error growth factor at the end."""
    return {
        "max_abs_ignored_km2_s": float(np.nanmax(np.abs(b.terms[0]))),
        "max_abs_p0_approx_km2_s": float(np.nanmax(np.abs(b.terms[1]))),
        "max_abs_fixed_ps_xy_km2_s": float(np.nanmax(np.abs(b.terms[2]))),
        "tas_total_start_km2_s": float(b.tas_total[0]),
        "tas_total_end_km2_s": float(b.tas_total[-1]),
        "band_total_start_km2_s": float(b.band_total[0]),
        "band_total_end_km2_s": float(b.band_total[-1]),
        "d_model_bias_min_km2_s": float(np.nanmin(b.d_model)),
        "d_model_bias_max_km2_s": float(np.nanmax(b.d_model)),
        "lat_d_model_bias_end_deg": float(b.lat_d_model_bias_deg[-1]),
        "error_growth_factor_end": float(1.0 / b.integrating[-1]),
    }
