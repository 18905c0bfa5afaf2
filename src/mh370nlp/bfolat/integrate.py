"""The p_z equation of the BFO-only method on a time grid (METHOD.md section 8).

The linear system ``dz/dt = a(t) - b(t) z`` (``z`` the aircraft's ``p_z`` and its sensitivities, ``b = v_sz/s_z``)
is stepped by the package's one integrator, :func:`mh370nlp.models.integrate.rk4` (or its ``euler``, the method's
own), on a grid that has every handshake as a node; :func:`hermite_at` reads it off between the nodes and
:func:`latitude_from_z` turns ``p_z`` into geodetic latitude.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..core.constants import DEG, WGS84_A_M, WGS84_B_M, WGS84_E2
from ..core.errors import DomainError
from ..models import geodesy
from ..models.integrate import euler, rk4

METHODS = ("euler", "rk4")
STEPPERS = {"euler": euler, "rk4": rk4}


def merge_times(*arrays, tol: float = 1e-6) -> np.ndarray:
    """The sorted union of the times in ``arrays``, times closer than ``tol`` (s) kept once."""
    t = np.sort(np.concatenate([np.atleast_1d(np.asarray(a, float)) for a in arrays]))
    keep = np.concatenate([[True], np.diff(t) > tol])
    return t[keep]


def time_grid(t0: float, t_end: float, dt: float, nodes) -> np.ndarray:
    """t0 + k dt up to t_end, with ``nodes`` (the handshakes) and t_end inserted: no step exceeds dt."""
    n = int(math.ceil((t_end - t0) / dt - 1e-9))
    return merge_times(np.minimum(t0 + dt * np.arange(n + 1), t_end), nodes, t_end)


def integrate_linear(grid: np.ndarray, rhs: Callable, z0: np.ndarray, method: str) -> tuple[np.ndarray, np.ndarray]:
    """Integrate the linear system dz/dt = a(t) - b(t) z on ``grid``; ``rhs(t) -> (a (len(t), m), b (len(t),))``
    (the columns of ``z`` are independent right-hand sides sharing b).  Returns z and the slope at the nodes.

    ``a`` and ``b`` are evaluated once for the whole grid (and its midpoints for RK4), vectorised; each step then
    looks up its stages by the fraction of the step (0, 1/2, 1), which the integrator passes exactly."""
    a_n, b_n = rhs(grid)
    a_m, b_m = rhs(0.5 * (grid[:-1] + grid[1:])) if method == "rk4" else (a_n[:-1], b_n[:-1])
    step = STEPPERS[method]
    z = np.empty_like(a_n)
    z[0] = z0
    for k in range(len(grid) - 1):
        h = grid[k + 1] - grid[k]
        stages = {0.0: (a_n[k], b_n[k]), 0.5: (a_m[k], b_m[k]), 1.0: (a_n[k + 1], b_n[k + 1])}

        def f(tau, x, _stages=stages, _h=h):  # tau: time since node k; x = [z]
            a, b = _stages[tau / _h]
            return [a - b * x[0]]

        (z[k + 1],) = step(f, 0.0, [z[k]], h)
    return z, a_n - b_n[:, None] * z


def hermite_at(grid: np.ndarray, z: np.ndarray, slope: np.ndarray, times) -> np.ndarray:
    """z at ``times``: the node value where a time is a node, cubic Hermite (with the slopes) in between."""
    from scipy.interpolate import CubicHermiteSpline  # here: a cost to every process (docs/performance.md)

    return CubicHermiteSpline(grid, z, slope, axis=0)(np.asarray(times, float))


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
