"""The BFO-only latitude document (``mh370nlp bfo-latitude``, Tas 2015): one run per start latitude.

Version 2.0 (the d_model bias apart from the band, with renamed budget keys; the inputs used).  Every key is
required, as in the hand-written schema of 2.0; null marks what cannot be computed.  1.x documents are refused
with a one-line error (re-run the command).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from .base import Document, NonNegative, Section, UtcTime

Latitude = Annotated[float, Field(ge=-90, le=90)]
Positive = Annotated[float, Field(gt=0)]
NullableNonNegative = Annotated[float, Field(ge=0)] | None
D_MODEL_BIAS = (
    "the shift Tas's first-order D gives the latitude: reconstructed minus true, positive north; not in lat_err_deg"
)


class MethodSettings(Section):
    """The settings of the run: the inputs, the integrator, the D(t) fit, the satellite and the starts."""

    name: str
    inputs: Literal["exact", "paper"] = Field(
        description="exact: the D terms from the package's BFO model at the logged times; paper: Tas's inputs, "
        "Ashton Table 9's printed terms at the paper's times (23:14 at 23:11)"
    )
    inputs_description: str
    integrator: Literal["euler", "rk4"]
    dt_s: Positive
    series_step_s: float
    n_steps: int = Field(ge=1)
    d_fit: Literal["poly1", "poly2", "poly3", "poly4", "poly5", "spline"]
    d_fit_description: str
    d_fit_rms_residual_hz: NonNegative
    h_m: float
    ephemeris: Literal["table4", "poly"]
    origin_ecef_km: list[float] = Field(min_length=3, max_length=3, description="Os, the origin of the frame")
    f_hz: float = Field(description="the uplink carrier frequency")
    t0_utc: UtcTime
    t_end_utc: UtcTime
    bfo_bias_hz: float
    lon0_deg: float
    lat0_deg: list[Latitude] = Field(min_length=1)


class DValue(Section):
    """D = BFO - dF_down - (df_sat + df_AFC) - bias at one BFO, and its fit."""

    name: str
    time_utc: UtcTime
    fit_time_utc: UtcTime = Field(
        description="ISO 8601 UTC: where the value enters the D(t) fit (the burst time, or the paper's)"
    )
    bfo_hz: float
    downlink_hz: float
    sat_afc_hz: float
    bias_hz: float
    d_hz: float
    d_fit_hz: float
    d_fit_residual_hz: float
    sigma_bfo_hz: Positive


class BudgetReference(Section):
    """The magnitudes Tas (2015) states, for comparison (km^2/s)."""

    ignored_max: float = Field(description="km^2/s")
    p0_max: float = Field(description="km^2/s")
    fixed_ps_xy_max: float = Field(description="km^2/s")
    total_start: float = Field(description="km^2/s")
    total_end: float = Field(description="km^2/s")


class HandshakeRow(Section):
    """The reconstruction at one handshake."""

    name: str
    time_utc: UtcTime
    t_rel_s: float = Field(description="seconds after the first BFO (19:41)")
    lat_deg: Latitude
    lon_deg: float | None = Field(description="on the handshake's BTO arc (null: none, or it misses the latitude)")
    v_lat_kt: float = Field(description="the northward speed")
    lat_err_deg: NullableNonNegative = Field(description="the band: the approximation budget plus truncation")
    lat_trunc_err_deg: NonNegative = Field(description="the integrator's truncation (Richardson)")
    lat_err_fit_deg: NullableNonNegative = Field(description="a D(t) error of the fit's RMS residual all night")
    lat_sigma_bfo_deg: NonNegative = Field(description="independent BFO noise of sigma_bfo")
    lat_d_model_bias_deg: float | None = Field(description=D_MODEL_BIAS)
    lat_bias_est_deg: float | None = Field(description="the signed budget's estimate of true minus reconstructed")
    dlat_dbias_deg_per_hz: float = Field(description="the latitude's sensitivity to the BFO bias")
    p_z_km: float
    bfo_hz: float | None
    bfo_used: bool
    bto_us: float | None
    bto_source: Literal["measured", "interpolated"] | None


class SeriesPoint(Section):
    """The reconstruction every series_step_s."""

    time_utc: UtcTime
    t_rel_s: float
    lat_deg: Latitude
    lon_deg: float | None
    v_lat_kt: float
    lat_err_deg: NullableNonNegative
    lat_err_fit_deg: NullableNonNegative
    lat_sigma_bfo_deg: NonNegative
    lat_d_model_bias_deg: float | None = Field(description=D_MODEL_BIAS)
    lat_bias_est_deg: float | None
    p_z_km: float
    v_pz_m_s: float
    d_fit_hz: float


class BudgetPoint(Section):
    """The terms of the exact equation p_z v_sz + s_z v_pz = R + ignored + p0_approx + fixed_ps_xy + d_model,
    signed, at one time (km^2/s)."""

    time_utc: UtcTime
    t_rel_s: float
    s_z_km: float
    v_sz_m_s: float
    ignored_sxy_vpxy_km2_s: float | None
    p0_approx_km2_s: float | None
    fixed_ps_xy_km2_s: float | None
    band_total_km2_s: float | None = Field(description="sum of |ignored|, |p0_approx|, |fixed_ps_xy|: the band's rate")
    d_model_bias_km2_s: float | None = Field(description="the d_model term, signed: a bias, not in the band")
    signed_sum_km2_s: float | None
    tas_total_km2_s: float | None
    d_fit_band_km2_s: float | None
    v_pz_err_m_s: float | None
    v_pz_rel_err: float | None = Field(description="dimensionless")
    tas_v_pz_err_m_s: float | None
    growth_integrating_factor: Positive = Field(description="dimensionless")
    error_growth_factor: Positive = Field(description="s_z(0)/s_z(t), dimensionless")


class BudgetSummary(Section):
    """The budget's extremes over the run."""

    max_abs_ignored_km2_s: float | None
    max_abs_p0_approx_km2_s: float | None
    max_abs_fixed_ps_xy_km2_s: float | None
    tas_total_start_km2_s: float | None
    tas_total_end_km2_s: float | None
    band_total_start_km2_s: float | None
    band_total_end_km2_s: float | None
    d_model_bias_min_km2_s: float | None
    d_model_bias_max_km2_s: float | None
    lat_d_model_bias_end_deg: float | None
    error_growth_factor_end: float | None = Field(description="dimensionless")


class Run(Section):
    """One start latitude."""

    lat0_deg: Latitude
    lon0_deg: float
    bfo_bias_hz: float
    h_m: float
    handshakes: list[HandshakeRow] = Field(min_length=1)
    series: list[SeriesPoint] = Field(min_length=2)
    error_budget: list[BudgetPoint] = Field(min_length=2)
    budget_summary: BudgetSummary


class Software(Section):
    name: str
    version: str


class BfoLatitudeDocument(Document):
    """The BFO-only latitude reconstruction of METHOD.md section 8, one run per start latitude. Units are in the
    names: _deg degrees, _kt knots, _hz hertz, _us microseconds, _km kilometres, _m metres, _s seconds, _m_s
    metres per second, _km2_s square kilometres per second; _rel_err and _factor are dimensionless. Times are
    ISO 8601 UTC; t_rel_s is seconds after the first BFO (19:41). Budget terms are signed so that the exact
    equation reads p_z v_sz + s_z v_pz = R + ignored + p0_approx + fixed_ps_xy + d_model (+ the D-fit misfit).
    The first three make the symmetric band (lat_err_deg, band_total_km2_s); d_model, Tas's first-order D, is a
    signed bias kept out of the band (d_model_bias_km2_s, and lat_d_model_bias_deg: its shift of the
    reconstructed latitude, reconstructed minus true, positive north). Schema 2.0: the bias apart from the band,
    and the inputs used (method.inputs). null: not computable (e.g. a BTO arc that misses the latitude)."""

    TITLE = "mh370nlp BFO-only latitude (Tas 2015)"
    SCHEMA_FILE = "bfo_latitude.schema.json"

    schema_version: Literal["2.0"] = "2.0"
    kind: Literal["mh370nlp.bfo_latitude"] = "mh370nlp.bfo_latitude"
    method: MethodSettings
    d_values: list[DValue] = Field(min_length=2)
    tas2015_budget_km2_s: BudgetReference = Field(description="the magnitudes Tas (2015) states, for comparison")
    runs: list[Run] = Field(min_length=1)
    warnings: list[str]
    software: Software
