"""The figure of a BFO-only latitude file: each run's path on the map, and lat(t) with its error band."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..core.constants import FT_M
from .common import clock_axis, hours, new_figure, num
from .maps import bto_arcs, draw_arcs, draw_radar, map_extent, setup_map


def plot_bfo_latitude(doc: dict[str, Any], *, coast: str = "l", title: str | None = None):
    """Map of each run's (lon, lat) series with the BTO arcs, and lat(t) for each lat0 with its error band."""
    runs = doc["runs"]
    if not isinstance(runs, list):
        raise TypeError("runs is not a list")
    fig = new_figure((13.0, 7.0))
    import matplotlib as mpl

    gs = fig.add_gridspec(1, 2, width_ratios=(1.0, 1.2))
    ax_map = fig.add_subplot(gs[0, 0])
    ax_lat = fig.add_subplot(gs[0, 1])
    ax_lat.set_label("bfo-latitude")
    colors = mpl.colormaps["tab10"]

    pts = []
    for r in runs:
        pts += [(num(p.get("lon_deg")), num(p.get("lat_deg"))) for p in r["series"]]
    extent = map_extent(pts)
    setup_map(ax_map, extent, coast)
    h_ft = num(runs[0].get("h_m")) / FT_M if runs else 35000.0
    if not math.isfinite(h_ft):
        h_ft = 35000.0
    draw_arcs(ax_map, bto_arcs(None, h_ft, (extent[2], extent[3])), extent)
    draw_radar(ax_map)

    for k, r in enumerate(runs):
        col = colors(k % 10)
        lab = f"lat0 {num(r['lat0_deg']):g}°"
        ser = r["series"]
        t = np.array([hours(p["time_utc"]) for p in ser])
        lat = np.array([num(p["lat_deg"]) for p in ser])
        err = np.array([num(p.get("lat_err_deg")) for p in ser])
        (ln,) = ax_lat.plot(t, lat, color=col, lw=1.2, label=lab)
        ln.set_gid("lat-series")
        band = ax_lat.fill_between(t, lat - err, lat + err, color=col, alpha=0.2, lw=0)
        band.set_gid("lat-band")
        hs = r.get("handshakes") or []
        (hm,) = ax_lat.plot(
            [hours(h["time_utc"]) for h in hs],
            [num(h.get("lat_deg")) for h in hs],
            ls="none",
            marker="o",
            ms=4,
            mfc="white",
            mec=col,
        )
        hm.set_gid("handshakes")
        (tr,) = ax_map.plot([num(p.get("lon_deg")) for p in ser], lat, color=col, lw=1.2, label=lab, zorder=3)
        tr.set_gid("trajectory")
        (mm,) = ax_map.plot(
            [num(h.get("lon_deg")) for h in hs],
            [num(h.get("lat_deg")) for h in hs],
            ls="none",
            marker="o",
            ms=4,
            mfc="white",
            mec=col,
            zorder=4,
        )
        mm.set_gid("handshakes")
    ax_lat.set_ylabel("latitude (°N)")
    ax_lat.set_title("BFO-only latitude lat(t) ± error band", fontsize=9)
    clock_axis(ax_lat)
    ax_lat.grid(True, lw=0.3, color="0.8")
    if runs:
        ax_lat.legend(fontsize=8)
    ax_map.legend(loc="lower left", fontsize=7)
    if title:
        ax_map.set_title(title, fontsize=9)
    return fig
