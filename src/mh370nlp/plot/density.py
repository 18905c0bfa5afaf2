"""The probability along the 7th arc of a sweep (``summary.json``'s ``arc7_density``) on the map and as a curve.

On the map each 0.1 deg bin is a marker on the 7th arc (at the bin's middle latitude, the arc at the height of
the best solution's 7th handshake), its area and colour scaled by the bin's probability (gid ``arc7-density``);
the 50 % and 95 % intervals are thick and thin bands along the arc (``arc7-interval``).  The curve (axes
``arc7-density``) is the probability per bin against latitude, with the fuel-confirmed subset's and the median.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .common import num


def _centres(d: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    edges = np.asarray(d["bins_lat_deg"], dtype=float)
    prob = np.asarray(d["probability"], dtype=float)
    if edges.size != prob.size + 1:
        raise ValueError("arc7_density: bins_lat_deg must hold one more edge than probability")
    return 0.5 * (edges[:-1] + edges[1:]), prob


def arc7_lon(lats: np.ndarray, arcs) -> np.ndarray:
    """Longitude of the 7th arc (the last of :func:`~.maps.bto_arcs`) at ``lats``."""
    _, lons, alats = arcs[-1]
    ok = np.isfinite(lons)
    return np.interp(lats, alats[ok], lons[ok], left=np.nan, right=np.nan)


def draw_density_on_map(ax, d: dict[str, Any], arcs, cmap) -> None:
    """The bins of ``d`` as markers along the 7th arc, and its 50 % and 95 % intervals."""
    lat, prob = _centres(d)
    lon = arc7_lon(lat, arcs)
    pmax = float(prob.max()) if prob.size and prob.max() > 0 else 1.0
    keep = prob > 1e-4 * pmax
    sc = ax.scatter(
        lon[keep],
        lat[keep],
        s=8.0 + 120.0 * prob[keep] / pmax,
        c=prob[keep],
        cmap=cmap,
        vmin=0.0,
        vmax=pmax,
        marker="o",
        edgecolors="none",
        alpha=0.85,
        zorder=6,
        label="probability along the 7th arc",
    )
    sc.set_gid("arc7-density")
    for key, lw in (("interval_95_deg", 2.0), ("interval_50_deg", 5.0)):
        s, n = (num(v) for v in d[key])
        if not (math.isfinite(s) and math.isfinite(n)):
            continue
        la = np.linspace(s, n, 30)
        (ln,) = ax.plot(
            arc7_lon(la, arcs),
            la,
            color="tab:red",
            lw=lw,
            alpha=0.45,
            solid_capstyle="butt",
            zorder=5,
            label=f"{key[9:11]} % interval",
        )
        ln.set_gid("arc7-interval")


def density_axes(ax, d: dict[str, Any]) -> None:
    """Probability per bin against latitude (all trajectories, and the fuel-confirmed subset's share)."""
    lat, prob = _centres(d)
    (ln,) = ax.step(lat, prob, where="mid", color="tab:red", lw=1.2, label="all")
    ln.set_gid("arc7-density-curve")
    fc = d.get("fuel_confirmed") or {}
    if fc.get("probability") and fc.get("bins_lat_deg"):
        flat, fprob = _centres(fc)
        mass = num(fc.get("probability_mass"))
        share = fprob * (mass if math.isfinite(mass) else 1.0)
        (f,) = ax.step(flat, share, where="mid", color="tab:green", lw=1.0, label="fuel-confirmed (share)")
        f.set_gid("arc7-density-fuel")
    med = num(d.get("median_lat_deg"))
    if math.isfinite(med):
        ax.axvline(med, color="k", lw=0.8, ls=":", label=f"median {med:.2f}°")
    ax.set_xlabel("latitude at the 7th arc (deg)")
    ax.set_ylabel("probability per 0.1° bin")
    ax.legend(fontsize=7)
    ax.set_label("arc7-density")
