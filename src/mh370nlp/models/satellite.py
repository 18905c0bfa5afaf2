"""Inmarsat-3F1 ephemerides: position (m) and velocity (m/s) in ECEF at any time, in both backends.

Two are selectable (METHOD.md section 2):

* ``"table4"``: cubic-Hermite interpolation of the 11 state vectors of Ashton et al. 2015 Table 4, using the
  published velocities; the default.
* ``"poly"``: the 6th-degree polynomial of the BFO-only method (Tas 2015), t in s after 2014-03-07T00:00Z.

Times outside an ephemeris' validity range raise :class:`~mh370nlp.errors.EphemerisRangeError` when numeric.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from functools import cache
from importlib import resources

import numpy as np

from ..core import ops
from ..core.errors import DataFileError, EphemerisRangeError
from ..core.timebase import format_clock, parse_utc

# Tas (2015) polynomial coefficients c0..c6, t in s after 2014-03-07T00:00Z; position m, velocity m/s.
_POLY = {
    "rx": [
        25390482.8946,
        -603.709190215,
        0.0202346407905,
        -3.51527772866e-07,
        3.336001796e-12,
        -1.62943435432e-17,
        3.16666502295e-23,
    ],
    "ry": [
        52828180.6019,
        -1335.18772729,
        0.0498326103051,
        -9.79751909045e-07,
        1.06955367164e-11,
        -6.14815083023e-17,
        1.45432521871e-22,
    ],
    "rz": [
        -13999389.4178,
        1383.34310161,
        -0.0643188230889,
        1.55178847604e-06,
        -1.92854573249e-11,
        1.17064142086e-16,
        -2.75704174714e-22,
    ],
    "vx": [
        589.937962045,
        -0.0634348200486,
        2.70332163472e-06,
        -5.89252174093e-11,
        6.97853792222e-16,
        -4.27753510762e-21,
        1.06352790169e-26,
    ],
    "vy": [
        -1689.70257166,
        0.143905678484,
        -4.9795915624e-06,
        8.966832853e-11,
        -8.86971097191e-16,
        4.57247710665e-21,
        -9.60218377943e-27,
    ],
    "vz": [
        1009.11103215,
        -0.103087216501,
        3.97737381779e-06,
        -6.86620866226e-11,
        5.40993469347e-16,
        -1.65772106007e-21,
        5.90565435208e-28,
    ],
}


def _horner(coeffs, t):
    acc = 0.0 * t + coeffs[-1]
    for c in reversed(coeffs[:-1]):
        acc = acc * t + c
    return acc


@dataclass(frozen=True)
class Ephemeris:
    """A satellite ephemeris valid on ``[t_min_s, t_max_s]`` (s after 2014-03-07T00:00Z)."""

    name: str
    t_min_s: float
    t_max_s: float
    description: str = ""
    _epochs_s: np.ndarray = field(default=None, repr=False)  # Hermite knots (table4 only)
    _pos_m: np.ndarray = field(default=None, repr=False)  # (n, 3)
    _vel_m_s: np.ndarray = field(default=None, repr=False)  # (n, 3)

    # ------------------------------------------------------------------------------------ public
    def check_time(self, t_s) -> None:
        """Raise EphemerisRangeError when a numeric time lies outside the validity range."""
        if ops.is_symbolic(t_s):
            return
        t = np.asarray(t_s, dtype=float)
        bad = (t < self.t_min_s - 1e-9) | (t > self.t_max_s + 1e-9) | ~np.isfinite(t)
        if np.any(bad):
            tb = float(np.atleast_1d(t)[np.atleast_1d(bad)][0])
            raise EphemerisRangeError(
                f"satellite ephemeris {self.name!r}: time {format_clock(tb) if np.isfinite(tb) else tb} UTC "
                f"({tb:.0f} s) outside its range {format_clock(self.t_min_s)}-{format_clock(self.t_max_s)}"
            )

    def state(self, t_s):
        """(position (x, y, z) in m, velocity (vx, vy, vz) in m/s), ECEF, at time ``t_s``.

        ``t_s`` may be a float, a NumPy array (the result broadcasts) or a CasADi symbol."""
        self.check_time(t_s)
        if self.name == "poly":
            pos = tuple(_horner(_POLY[k], t_s) for k in ("rx", "ry", "rz"))
            vel = tuple(_horner(_POLY[k], t_s) for k in ("vx", "vy", "vz"))
            return pos, vel
        return self._hermite(t_s)

    def position(self, t_s):
        """ECEF position (m) at ``t_s``."""
        return self.state(t_s)[0]

    def velocity(self, t_s):
        """ECEF velocity (m/s) at ``t_s``."""
        return self.state(t_s)[1]

    # ---------------------------------------------------------------------------------- internals
    def _segment_coeffs(self, k: int, tau, h: float):
        """Cubic Hermite basis on segment k at normalised time tau in [0, 1] (extrapolates outside)."""
        t2, t3 = tau * tau, tau * tau * tau
        h00 = 2 * t3 - 3 * t2 + 1
        h10 = t3 - 2 * t2 + tau
        h01 = -2 * t3 + 3 * t2
        h11 = t3 - t2
        d00 = (6 * t2 - 6 * tau) / h
        d10 = (3 * t2 - 4 * tau + 1) / h
        d01 = (-6 * t2 + 6 * tau) / h
        d11 = (3 * t2 - 2 * tau) / h
        p0, p1, v0, v1 = self._pos_m[k], self._pos_m[k + 1], self._vel_m_s[k], self._vel_m_s[k + 1]
        pos = tuple(h00 * p0[i] + h10 * h * v0[i] + h01 * p1[i] + h11 * h * v1[i] for i in range(3))
        vel = tuple(d00 * p0[i] + d10 * h * v0[i] + d01 * p1[i] + d11 * h * v1[i] for i in range(3))
        return pos, vel

    def _hermite(self, t_s):
        ep = self._epochs_s
        nseg = len(ep) - 1
        if ops.is_symbolic(t_s):
            # Select the segment with if_else; adjacent cubics meet with equal value and slope at the knots,
            # so the selection keeps position and velocity continuous.
            pos, vel = self._extrapolate(t_s, 0)
            for k in range(nseg):
                h = ep[k + 1] - ep[k]
                pk, vk = self._segment_coeffs(k, (t_s - ep[k]) / h, h)
                pos = tuple(ops.where(t_s >= ep[k], pk[i], pos[i]) for i in range(3))
                vel = tuple(ops.where(t_s >= ep[k], vk[i], vel[i]) for i in range(3))
            pe, ve = self._extrapolate(t_s, -1)
            pos = tuple(ops.where(t_s > ep[-1], pe[i], pos[i]) for i in range(3))
            vel = tuple(ops.where(t_s > ep[-1], ve[i], vel[i]) for i in range(3))
            return pos, vel
        t = np.asarray(t_s, dtype=float)
        k = np.clip(np.searchsorted(ep, t, side="right") - 1, 0, nseg - 1)
        h = ep[k + 1] - ep[k]
        tau = (t - ep[k]) / h
        t2, t3 = tau * tau, tau * tau * tau
        h00, h10, h01, h11 = 2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + tau, -2 * t3 + 3 * t2, t3 - t2
        d00, d10 = (6 * t2 - 6 * tau) / h, (3 * t2 - 4 * tau + 1) / h
        d01, d11 = (-6 * t2 + 6 * tau) / h, (3 * t2 - 2 * tau) / h
        p0, p1 = self._pos_m[k], self._pos_m[k + 1]
        v0, v1 = self._vel_m_s[k], self._vel_m_s[k + 1]
        pos = [h00 * p0[..., i] + h10 * h * v0[..., i] + h01 * p1[..., i] + h11 * h * v1[..., i] for i in range(3)]
        vel = [d00 * p0[..., i] + d10 * h * v0[..., i] + d01 * p1[..., i] + d11 * h * v1[..., i] for i in range(3)]
        for end, mask in ((0, t < ep[0]), (-1, t > ep[-1])):
            if np.any(mask):
                pe, ve = self._extrapolate(t, end)
                pos = [np.where(mask, pe[i], pos[i]) for i in range(3)]
                vel = [np.where(mask, ve[i], vel[i]) for i in range(3)]
        return tuple(pos), tuple(vel)

    def _extrapolate(self, t_s, end: int):
        """Beyond the first or last knot: constant acceleration from the end state, the acceleration taken
        from the two end velocities.  Continuous in position and velocity at the knot, and far steadier than
        extending the end cubic (which amplifies the 0.1 km rounding of the table)."""
        ep, p, v = self._epochs_s, self._pos_m, self._vel_m_s
        k0, k1 = (0, 1) if end == 0 else (-1, -2)
        acc = (v[k0] - v[k1]) / (ep[k0] - ep[k1])
        dt = t_s - ep[k0]
        pos = tuple(p[k0][i] + v[k0][i] * dt + 0.5 * acc[i] * dt * dt for i in range(3))
        vel = tuple(v[k0][i] + acc[i] * dt for i in range(3))
        return pos, vel


def _read_table4():
    src = resources.files("mh370nlp") / "data" / "satellite_ashton_table4.csv"
    with src.open() as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    try:
        t = np.array([parse_utc(r["time_utc"]) for r in rows])
        pos = np.array([[float(r[k]) * 1e3 for k in ("x_km", "y_km", "z_km")] for r in rows])
        vel = np.array([[float(r[k]) * 1e3 for k in ("vx_km_s", "vy_km_s", "vz_km_s")] for r in rows])
    except (KeyError, ValueError) as exc:
        raise DataFileError(str(src), f"malformed satellite table: {exc}") from None
    return t, pos, vel


# Validity ranges.  Table 4 spans 16:30-00:20; the constant-acceleration extrapolation is trusted 30 min beyond
# (checked against the 1-s ephemeris within 1 km in the tests).  The polynomial was fitted for the flight, 16:00-01:00.
_HERMITE_MARGIN_S = 1800.0
POLY_RANGE_S = (16 * 3600.0, 86400.0 + 3600.0)


@cache
def ephemeris(name: str = "table4") -> Ephemeris:
    """The named ephemeris: ``"table4"`` (Ashton Table 4, cubic Hermite) or ``"poly"`` (Tas polynomial)."""
    if name in ("table4", "ashton", "hermite"):
        t, pos, vel = _read_table4()
        return Ephemeris(
            "table4",
            float(t[0] - _HERMITE_MARGIN_S),
            float(t[-1] + _HERMITE_MARGIN_S),
            "cubic Hermite through Ashton et al. 2015 Table 4",
            t,
            pos,
            vel,
        )
    if name in ("poly", "tas", "polynomial"):
        return Ephemeris("poly", *POLY_RANGE_S, "6th-degree polynomial of Tas (2015)")
    raise ValueError(f"unknown ephemeris {name!r}; choose 'table4' or 'poly'")


EPHEMERIDES = ("table4", "poly")


def resolve(eph: Ephemeris | str | None = None) -> Ephemeris:
    """An :class:`Ephemeris` from an ephemeris, its name, or None (the default, ``"table4"``)."""
    if eph is None:
        return ephemeris("table4")
    return ephemeris(eph) if isinstance(eph, str) else eph
