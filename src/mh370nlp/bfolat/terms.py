"""The inputs of the BFO-only latitude method (METHOD.md section 8): the pings, and ``D(t)`` from each BFO.

Each measured BFO is stripped of the terms that do not depend on the aircraft, every one taken from the
foundation's BFO model (:mod:`mh370nlp.models.bfo`, Ashton eq. 2)::

    D = BFO - dF_down(t) - (df_sat + df_AFC)(t) - df_bias

which leaves the frequency-compensated Doppler ``D = dF_up + df_comp`` (at zero rate of climb).  Both parts of
the uplink Doppler stay in ``D`` (aircraft and satellite motion): the method's definition of ``D`` needs them.
With ``p`` and ``s`` the aircraft and the satellite measured from the nominal satellite
``Os = (18155, 38063, 0) km`` (ECEF), Tas writes ``D = f / (c |p|) (p . v_s + s . (v_p - v_s))``; that equals
``dF_up + df_comp`` when ``|p - s| = |p|`` (see :func:`tas_doppler_hz` and the ``d_model`` budget term).

**Two sets of inputs** (``inputs=``, :data:`INPUTS`):

* ``"exact"`` (default): every removed term computed at the burst's logged time (:func:`d_terms`);
* ``"paper"``: Tas's own inputs (:func:`paper_d_terms`): ``dF_down`` and ``df_sat + df_AFC`` as Ashton et al.
  (2015) print them in Table 9, to the whole hertz (:data:`ASHTON_TABLE9_TERMS_HZ`), at Table 9's times, except
  that the paper's list of times puts the 23:14 value at "23:11" (:data:`PAPER_TIME_MOVES`).  The value enters
  the fit of ``D(t)`` at that time (``fit_time_s``); the BFO and the bias are the same as for ``"exact"``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.constants import BFO_BIAS_HZ, C_M_S, F_UP_HZ
from ..core.errors import Mh370Error
from ..core.timebase import format_clock, parse_utc
from ..models import bfo, satellite

OS_TAS_ECEF_M = (18155.0e3, 38063.0e3, 0.0)
"""Tas's origin Os, the nominal satellite, ECEF (m) (METHOD.md section 8)."""

INPUTS = ("exact", "paper")

ASHTON_TABLE9_TERMS_HZ = (
    # (time UTC, dF_down Hz, df_sat + df_AFC Hz), as printed (whole Hz): Ashton et al. 2015, J. Navigation 68(1),
    # Table 9; the same rows as data/raw/ashton-2015-jnav/table9_example_reconstructed_path.csv (a test checks it)
    ("16:30:00", -85.0, 29.0),
    ("16:42:31", -79.0, 27.0),
    ("16:55:53", -76.0, 26.0),
    ("17:07:19", -72.0, 24.0),
    ("18:25:27", -37.0, 11.0),
    ("18:39:58", -30.0, 8.0),
    ("19:41:03", 0.0, -1.0),
    ("20:41:05", 29.0, -1.0),
    ("21:41:27", 55.0, -18.0),
    ("22:41:22", 78.0, -29.0),
    ("23:14:00", 88.0, -33.0),
    ("00:11:00", 101.0, -38.0),
    ("00:19:29", 102.0, -38.0),
)
PAPER_TIME_MOVES = {"23:14:00": "23:11:00"}
"""Where Tas's list of times differs from Table 9's: the 23:14 value is listed (and fitted) at "23:11"."""
PAPER_MATCH_S = 60.0  # a BFO takes the Table 9 row printed within this many seconds of it


class BfoLatitudeError(Mh370Error, ValueError):
    """Bad input to the BFO-only latitude method (a latitude outside [-90, 90], a non-positive step, ...)."""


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


@dataclass(frozen=True)
class DTerms:
    """``D = BFO - dF_down - (df_sat + df_AFC) - df_bias`` at one burst (Hz), every removed term from :mod:`bfo`."""

    time_s: float
    bfo_hz: float
    downlink_hz: float
    sat_afc_hz: float
    bias_hz: float
    fit_time_s: float | None = None  # where the value enters the fit of D(t), when not at time_s

    @property
    def d_hz(self) -> float:
        return self.bfo_hz - self.downlink_hz - self.sat_afc_hz - self.bias_hz

    @property
    def t_fit_s(self) -> float:
        return self.time_s if self.fit_time_s is None else self.fit_time_s


def d_terms(t_s: float, bfo_hz: float, *, bias_hz: float = BFO_BIAS_HZ, eph=None, sat_afc=bfo.sat_afc_hz) -> DTerms:
    """The frequency-compensated Doppler of one burst and the terms removed to get it (Ashton eq. 2 terms of
    :func:`mh370nlp.models.bfo.bfo_terms`: ``downlink_hz``, ``sat_afc_hz``, ``bias_hz``)."""
    return DTerms(
        time_s=float(t_s),
        bfo_hz=float(bfo_hz),
        downlink_hz=float(bfo.downlink_doppler_hz(t_s, eph=eph)),
        sat_afc_hz=float(sat_afc(t_s) if callable(sat_afc) else sat_afc),
        bias_hz=float(bias_hz),
    )


def paper_d_terms(t_s: float, bfo_hz: float, *, bias_hz: float = BFO_BIAS_HZ) -> DTerms:
    """The paper's D of the burst at ``t_s``: the Table 9 row printed within a minute of it, its terms to the
    whole hertz, placed in the fit at the paper's time for that row (23:14 at "23:11")."""
    rows = [(parse_utc(clock), clock, down, sat) for clock, down, sat in ASHTON_TABLE9_TERMS_HZ]
    t_row, clock, down, sat = min(rows, key=lambda r: abs(r[0] - t_s))
    if abs(t_row - t_s) > PAPER_MATCH_S:
        raise BfoLatitudeError(
            f"inputs 'paper': Ashton Table 9 prints no terms within {PAPER_MATCH_S:g} s of the BFO at "
            f"{format_clock(t_s)}"
        )
    return DTerms(
        time_s=float(t_s),
        bfo_hz=float(bfo_hz),
        downlink_hz=down,
        sat_afc_hz=sat,
        bias_hz=float(bias_hz),
        fit_time_s=parse_utc(PAPER_TIME_MOVES.get(clock, clock)),
    )


def tas_doppler_hz(t_s, p_ecef, v_ecef, *, eph=None, origin=OS_TAS_ECEF_M, f_hz: float = F_UP_HZ):
    """Tas's ``D = f / (c |p|) (p . v_s + s . (v_p - v_s))`` (Hz), p and s measured from ``origin``.  Numeric."""
    s_abs, v_s = satellite.resolve(eph).state(t_s)
    o = [np.asarray(c, float) for c in origin]
    p = [np.asarray(p_ecef[i], float) - o[i] for i in range(3)]
    s = [np.asarray(s_abs[i], float) - o[i] for i in range(3)]
    vp = [np.asarray(c, float) for c in v_ecef]
    vs = [np.asarray(c, float) for c in v_s]
    pn = np.sqrt(sum(c * c for c in p))
    num = sum(p[i] * vs[i] + s[i] * (vp[i] - vs[i]) for i in range(3))
    return f_hz / (C_M_S * pn) * num
