"""The smooth fit of ``D(t)`` through the per-burst values (METHOD.md section 8).

``D(t)`` is a weighted least-squares polynomial in time through the six values, cubic by default
(``d_fit="poly3"``: four parameters on six points, so it smooths rather than interpolates; the real data leave
residuals of 0.5-3.8 Hz, inside the 7 Hz BFO noise).  ``d_fit="spline"`` is the cubic smoothing spline at the noise
level (:class:`scipy.interpolate.UnivariateSpline`, weights ``1/sigma``, ``s = n``); on the real data it has no
interior knot and is the same cubic.  ``"poly1"``..``"poly5"`` are offered (``poly5`` interpolates).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .terms import BfoLatitudeError

D_FITS = ("poly1", "poly2", "poly3", "poly4", "poly5", "spline")


@dataclass(frozen=True)
class DFit:
    """The smooth fit ``D(t)`` (Hz) through the per-burst values; call it with times in s.

    ``fn`` is the fitted function of the time in hours after ``t0_s``."""

    kind: str
    t0_s: float
    times_s: tuple[float, ...]
    d_hz: tuple[float, ...]
    sigma_hz: tuple[float, ...]
    fn: Callable = field(repr=False, compare=False, default=None)

    def __call__(self, t_s):
        return self.fn((np.asarray(t_s, float) - self.t0_s) / 3600.0)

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
        from scipy.interpolate import UnivariateSpline  # here: a cost to every process (docs/performance.md)

        fn = UnivariateSpline(x, d, w=1.0 / sig, k=3, s=float(len(t)))
    else:
        deg = int(kind[4:])
        if len(t) < deg + 1:
            raise BfoLatitudeError(f"a degree-{deg} D(t) fit needs at least {deg + 1} BFOs, got {len(t)}")
        fn = np.polynomial.Polynomial(np.polynomial.polynomial.polyfit(x, d, deg, w=1.0 / sig))
    return DFit(kind, t0, tuple(map(float, t)), tuple(map(float, d)), tuple(map(float, sig)), fn)
