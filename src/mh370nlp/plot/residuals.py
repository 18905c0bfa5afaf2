"""The residual panels of a solution figure: the arc distances d_i, the BTO and the BFO residuals."""

from __future__ import annotations

import math

import numpy as np

from .common import clock_axis, hours, num


def residual_axes(ax_d, ax_bto, ax_bfo, solutions, eps, cmap, norm) -> None:
    """Arc distances d_i per fitted arc, BTO and BFO residuals against time, one colour per solution by epsilon."""
    ax_d.set_label("arc-distance")
    ax_bto.set_label("bto-residual")
    ax_bfo.set_label("bfo-residual")
    n = max(len(solutions), 1)
    width = 0.8 / n
    for k, s in enumerate(solutions):
        col = cmap(norm(eps[k])) if math.isfinite(eps[k]) else "k"
        hs = s["handshakes"]
        fit = [h for h in hs if h.get("used_in_fit") and h.get("arc") is not None]
        rows = fit or [h for h in hs if h.get("arc") is not None and h.get("arc_distance_km") is not None]
        arcs = [float(h["arc"]) for h in rows]
        d = [num(h.get("arc_distance_km")) for h in rows]
        if n <= 6:
            bars = ax_d.bar(np.asarray(arcs) + (k - (n - 1) / 2) * width, d, width=width, color=col)
            for patch in bars:
                patch.set_gid("arc-distance")
        else:
            (ln,) = ax_d.plot(arcs, d, ls="none", marker="o", ms=3, color=col)
            ln.set_gid("arc-distance")
        for ax, key in ((ax_bto, "bto_residual_us"), (ax_bfo, "bfo_residual_hz")):
            have = [h for h in hs if h.get(key) is not None]
            t = np.array([hours(h["time_utc"]) for h in have])
            r = np.array([num(h[key]) for h in have])
            used = np.array([bool(h.get("used_in_fit")) for h in have], dtype=bool)
            if t.size:
                (a,) = ax.plot(
                    t[used],
                    r[used],
                    ls="-",
                    lw=0.6,
                    marker="o",
                    ms=3.5,
                    color=col,
                    label="used in fit" if k == 0 else "_u",
                )
                (b,) = ax.plot(
                    t[~used],
                    r[~used],
                    ls="none",
                    marker="o",
                    ms=3.5,
                    mfc="none",
                    mec=col,
                    label="not used" if k == 0 else "_n",
                )
                a.set_gid(key)
                b.set_gid(key)
    ax_d.axhline(0.0, color="0.5", lw=0.5)
    ax_d.set_xlabel("arc")
    ax_d.set_ylabel("d_i (km)")
    ax_d.set_title("arc distance d_i (fitted arcs)", fontsize=9)
    for ax, ylab, ttl in (
        (ax_bto, "BTO residual (µs)", "BTO residuals"),
        (ax_bfo, "BFO residual (Hz)", "BFO residuals"),
    ):
        ax.axhline(0.0, color="0.5", lw=0.5)
        ax.set_ylabel(ylab)
        ax.set_title(ttl, fontsize=9)
        clock_axis(ax)
        ax.grid(True, lw=0.3, color="0.8")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
