"""Magnetic declination over the route, for the magnetic navigation modes (METHOD.md section 9).

The declination (deg, east positive) comes from the World Magnetic Model WMM2010 (NOAA/BGS; valid 2010.0-2015.0)
as the maintained package ``pygeomag`` computes it, for the epoch of the flight (2014-03-08, decimal year
2014.18) at a cruise altitude.  It is computed once on a 1-degree grid over the route and enters the models,
NumPy and CasADi alike, through the package's one multilinear kernel (:mod:`mh370nlp.core.multilinear`), so that
an NLP sees a smooth-enough function with cheap derivatives.  An aircraft's own magnetic-variation table differs
from WMM by up to about 1 deg (DSTG); a mode's fit carries that much model error.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

import numpy as np

from ..core.errors import Mh370Error
from ..core.multilinear import MultilinearKernel

MODEL = "WMM2010"
COEFFICIENTS = "wmm/WMM_2010.COF"  # the file of pygeomag's WMM2010 coefficients
EPOCH_YEAR = 2014.0 + 66.5 / 365.0  # 2014-03-08T12Z as a decimal year (2014.18)
ALTITUDE_KM = 10.0  # cruise altitude of the table (declination changes by ~0.01 deg per 10 km of height)
LAT_RANGE_DEG = (-60.0, 40.0)
LON_RANGE_DEG = (50.0, 130.0)
STEP_DEG = 1.0


def _geomag():
    try:
        from pygeomag import GeoMag
    except ImportError:  # pragma: no cover - a dependency of the package
        raise Mh370Error("the magnetic navigation modes need pygeomag: pip install pygeomag") from None
    return GeoMag(coefficients_file=COEFFICIENTS)


def package_version() -> str:
    from importlib.metadata import version

    return f"pygeomag {version('pygeomag')}"


def declination_deg(lat_deg, lon_deg, *, year: float = EPOCH_YEAR, alt_km: float = ALTITUDE_KM) -> np.ndarray:
    """WMM2010 declination (deg, east positive) at points (NumPy, element by element; the reference)."""
    g = _geomag()
    lat, lon = np.broadcast_arrays(np.asarray(lat_deg, float), np.asarray(lon_deg, float))
    out = np.empty(lat.shape)
    for i in np.ndindex(lat.shape):
        lon_i = ((lon[i] + 180.0) % 360.0) - 180.0
        out[i] = g.calculate(glat=float(lat[i]), glon=float(lon_i), alt=alt_km, time=year).d
    return out


@dataclass(frozen=True)
class DeclinationTable:
    """The declination on a lat/lon grid and its interpolant (both backends): ``table(lat_deg, lon_deg)``."""

    lats_deg: np.ndarray
    lons_deg: np.ndarray
    values_deg: np.ndarray  # (lat, lon)
    model: str = MODEL
    year: float = EPOCH_YEAR
    alt_km: float = ALTITUDE_KM
    kernel: object = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        axes = (self.lats_deg, self.lons_deg)
        object.__setattr__(self, "kernel", MultilinearKernel(axes, self.values_deg[None], ("lat_deg", "lon_deg")))

    def __call__(self, lat_deg, lon_deg):
        """Declination (deg, east positive) at ``lat_deg``, ``lon_deg`` (clamped to the table)."""
        return self.kernel(lat_deg, lon_deg)[0]

    def describe(self) -> dict:
        """What the outputs cite: the model, its package and version, the epoch and the table."""
        return {
            "model": self.model,
            "package": package_version(),
            "epoch_year": round(self.year, 4),
            "altitude_km": self.alt_km,
            "grid": f"{self.lats_deg[0]:g}..{self.lats_deg[-1]:g} N x {self.lons_deg[0]:g}..{self.lons_deg[-1]:g} E, "
            f"{self.lats_deg[1] - self.lats_deg[0]:g} deg",
        }


@cache
def declination_table() -> DeclinationTable:
    """The route's table (computed once per process, at every ``STEP_DEG`` node of the route's box)."""
    lats = np.arange(LAT_RANGE_DEG[0], LAT_RANGE_DEG[1] + 0.5 * STEP_DEG, STEP_DEG)
    lons = np.arange(LON_RANGE_DEG[0], LON_RANGE_DEG[1] + 0.5 * STEP_DEG, STEP_DEG)
    la, lo = np.meshgrid(lats, lons, indexing="ij")
    return DeclinationTable(lats, lons, declination_deg(la, lo))
