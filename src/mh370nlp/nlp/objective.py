"""The least-squares residuals of a flight hypothesis, written once for the NLP (CasADi) and the grid (NumPy).

``"arc-distance"``
    d_i / 1 km, the signed distance from the aircraft to the i-th BTO arc (the optimal-search paper's
    inconsistency: epsilon = sqrt(sum d_i^2));
``"bto"``
    (BTO_pred - BTO_obs) / sigma_BTO;
``"bto+bfo"``
    the BTO residuals, (BFO_pred - BFO_obs) / sigma_BFO at the fitted BFOs, and the prior residual of the BFO
    bias, (b - b_prior) / sigma_b (DSTG: a 25 Hz prior around 150 Hz).

States are the powered-flight components (lat_deg, lon_deg, track_deg, fuel_t) at each observation, as CasADi
scalars or NumPy arrays (one trajectory per element); the result is a list of residuals of the same kind.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..core.constants import BFO_BIAS_HZ, BTO_BIAS_US
from ..models import bfo, bto
from ..models.atmosphere import fl_to_m
from ..models.dynamics import FlightModel

OBJECTIVES = ("arc-distance", "bto", "bto+bfo")


@dataclass(frozen=True)
class Observation:
    """One observation the objective uses."""

    name: str
    time_s: float
    bto_us: float | None
    sigma_bto_us: float | None
    bfo_hz: float | None = None
    sigma_bfo_hz: float | None = None
    use_bto: bool = True
    use_bfo: bool = False

    @property
    def fits_bto(self) -> bool:
        return self.use_bto and self.bto_us is not None

    @property
    def fits_bfo(self) -> bool:
        return self.use_bfo and self.bfo_hz is not None


@dataclass(frozen=True)
class Residuals:
    """The residual vector of ``kind`` over ``observations`` (see the module doc)."""

    kind: str
    observations: tuple[Observation, ...]
    model: FlightModel
    eph: str = "table4"
    bto_bias_us: float = BTO_BIAS_US
    bfo_bias_prior_hz: float = BFO_BIAS_HZ
    bfo_bias_sigma_hz: float = 25.0

    def __post_init__(self) -> None:
        if self.kind not in OBJECTIVES:
            raise ValueError(f"unknown objective {self.kind!r}; choose one of {', '.join(OBJECTIVES)}")

    @property
    def fits_bfo(self) -> bool:
        return self.kind == "bto+bfo"

    def arc_distances_km(self, states: Sequence, params: Sequence) -> list:
        """d_i (km) at every observation fitted by its BTO: the paper's inconsistency terms."""
        h = fl_to_m(params[3])
        return [
            bto.arc_distance_m(o.time_s, o.bto_us, x[0], x[1], h, eph=self.eph, bias_us=self.bto_bias_us) / 1000.0
            for o, x in zip(self.observations, states, strict=True)
            if o.fits_bto
        ]

    def __call__(self, states: Sequence, params: Sequence, weather, bfo_bias_hz=None) -> list:
        """The residuals at ``states`` (one state per observation), parameters and BFO bias."""
        if self.kind == "arc-distance":
            return self.arc_distances_km(states, params)
        h = fl_to_m(params[3])
        res = []
        for o, x in zip(self.observations, states, strict=True):
            if o.fits_bto:
                pred = bto.bto_us_geodetic(o.time_s, x[0], x[1], h, eph=self.eph, bias_us=self.bto_bias_us)
                res.append((pred - o.bto_us) / o.sigma_bto_us)
            if self.fits_bfo and o.fits_bfo:
                fd = self.model.flight_data(o.time_s, list(x), list(params), weather)
                pred = bfo.bfo_hz(o.time_s, x[0], x[1], h, fd["ve_m_s"], fd["vn_m_s"], 0.0, bias_hz=bfo_bias_hz,
                                  eph=self.eph)  # fmt: skip
                res.append((pred - o.bfo_hz) / o.sigma_bfo_hz)
        if self.fits_bfo:
            res.append((bfo_bias_hz - self.bfo_bias_prior_hz) / self.bfo_bias_sigma_hz)
        return res
