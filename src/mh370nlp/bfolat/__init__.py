"""BFO-only latitude reconstruction of Niels Tas (v0.3, June 2015), METHOD.md section 8.

An estimator of the aircraft's latitude from the BFOs alone, independent of the flight-dynamics NLP:

* :mod:`.terms`: ``D = BFO - dF_down - (df_sat + df_AFC) - df_bias`` per burst (the foundation's BFO terms, or
  with ``inputs="paper"`` the terms as Ashton's Table 9 prints them at the paper's times), and Tas's closed form
  of ``D``;
* :mod:`.fit`: the smooth fit ``D(t)`` (a weighted cubic by default);
* :mod:`.integrate`: the p_z equation on a time grid, with the package's RK4 (or Euler, the method's own);
* :mod:`.budget`: the error budget along the reconstructed path: the symmetric latitude band, and the signed bias
  of Tas's first-order ``D`` (``d_model``);
* :mod:`.method`: :func:`bfo_latitude`, the longitudes from the BTO arcs and the rows of the result;
* :mod:`.result`: :class:`BfoLatitudeResult`, its JSON document and its table.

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

Times are s after 2014-03-07T00:00Z inside, ISO 8601 UTC in the results; units are in the names.
"""

from .budget import TAS2015_BUDGET_KM2_S, ErrorBudget, budget_terms_km2_s, error_budget
from .fit import D_FITS, DFit, fit_d
from .integrate import METHODS, integrate_linear, latitude_from_z
from .method import DEFAULT_H_M, DEFAULT_LAT0_DEG, DEFAULT_LON0_DEG, bfo_latitude
from .result import BfoLatitudeResult, BfoLatitudeRun, format_table
from .terms import (
    ASHTON_TABLE9_TERMS_HZ,
    INPUTS,
    OS_TAS_ECEF_M,
    PAPER_TIME_MOVES,
    BfoLatitudeError,
    DTerms,
    Ping,
    d_terms,
    default_pings,
    paper_d_terms,
    tas_doppler_hz,
)

__all__ = [
    "ASHTON_TABLE9_TERMS_HZ",
    "DEFAULT_H_M",
    "DEFAULT_LAT0_DEG",
    "DEFAULT_LON0_DEG",
    "D_FITS",
    "INPUTS",
    "METHODS",
    "OS_TAS_ECEF_M",
    "PAPER_TIME_MOVES",
    "TAS2015_BUDGET_KM2_S",
    "BfoLatitudeError",
    "BfoLatitudeResult",
    "BfoLatitudeRun",
    "DFit",
    "DTerms",
    "ErrorBudget",
    "Ping",
    "bfo_latitude",
    "budget_terms_km2_s",
    "d_terms",
    "default_pings",
    "error_budget",
    "fit_d",
    "format_table",
    "integrate_linear",
    "latitude_from_z",
    "paper_d_terms",
    "tas_doppler_hz",
]
