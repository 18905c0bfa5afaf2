"""The probability along the 7th arc: every evaluated trajectory of a region box weighted by its likelihood and
by the volume of the box it stands for.

The prior is uniform over the region box (TTT, TK, the speed and FL, each over ``[lower, upper]`` of its
axis).  The likelihood of a trajectory is ``exp(-chi2 / 2)`` of the residuals over sigma
(:class:`mh370nlp.search.likelihood.Likelihood`: the BTO over sigma_BTO at every fitted arc, and under the
joint objective the BFO over sigma_BFO with the bias marginalised).  Each evaluated trajectory stands for a cell
of the box (:mod:`mh370nlp.search.boxgrid`): a point of the region (or of a refinement) for its own cell, a
point of the screen for its own cell and the cells of the unevaluated grid points nearest to it.  The
posterior mass of a cell is its likelihood times its volume, placed at the latitude of the trajectory at t7
(where it crosses the 7th arc); the density is the normalised sum of the masses in 0.1-deg bins of latitude.
The median and the central (equal-tailed) intervals are quantiles of that weighted sample.

Convergence: the cells that hold 95 % of the mass are halved (along the axes over which chi^2 changes by more
than 1 from the cell to its neighbours) and the children evaluated (:func:`cells_to_refine`), until the median
moves by less than ``sweep.density_tol_deg`` (0.05 deg).

What it leaves out: the result is conditional on this problem's hypothesis (its navigation and speed modes,
its fuel bookkeeping and end of flight, and the box); other hypotheses are compared by ``mh370nlp compare``.
The fuel-confirmed subset weights only the trajectories whose fuel error is within the problem's
``fuel.confirmed_within_pct``, with the same prior and likelihood.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..inputs.problem import PARAMS

INTERVALS = (50, 90, 95)

SPLIT_CHI2 = 1.0  # a cell is halved along an axis when chi^2 changes by more than this over half its width


def weighted_quantiles(x: np.ndarray, w: np.ndarray, qs) -> list[float]:
    """Quantiles of a weighted sample (the weighted empirical distribution, linear between the midpoints of
    the sorted points' masses)."""
    x, w = np.asarray(x, dtype=float), np.asarray(w, dtype=float)
    o = np.argsort(x, kind="stable")
    x, w = x[o], w[o]
    c = (np.cumsum(w) - 0.5 * w) / w.sum()
    return [float(np.interp(q, c, x)) for q in qs]


def log_mass(chi2: np.ndarray, volume: np.ndarray) -> np.ndarray:
    """ln(likelihood x volume) of each cell (up to a constant)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        out = -0.5 * np.asarray(chi2, dtype=float) + np.log(np.asarray(volume, dtype=float))
    return np.where(np.isfinite(out), out, -np.inf)


def masses(chi2: np.ndarray, volume: np.ndarray) -> np.ndarray:
    """The posterior mass of each cell, normalised to 1."""
    lm = log_mass(chi2, volume)
    top = np.max(lm)
    if not np.isfinite(top):
        return np.zeros_like(lm)
    m = np.exp(lm - top)
    return m / m.sum()


def arc7_density(lat7: np.ndarray, mass: np.ndarray, bin_deg: float) -> dict[str, Any] | None:
    """Bins (edges, deg), probability per bin, median and the central intervals of masses at latitudes
    ``lat7`` (``None`` when there is no mass)."""
    lat7, mass = np.asarray(lat7, dtype=float), np.asarray(mass, dtype=float)
    ok = np.isfinite(lat7) & (mass > 0)
    if not np.any(ok) or mass[ok].sum() <= 0:
        return None
    lat, w = lat7[ok], mass[ok] / mass[ok].sum()
    lo = math.floor(lat.min() / bin_deg) * bin_deg
    hi = math.ceil(lat.max() / bin_deg) * bin_deg
    n = max(1, round((hi - lo) / bin_deg))
    edges = lo + bin_deg * np.arange(n + 1)
    prob, _ = np.histogram(lat, bins=edges, weights=w)
    qs = [0.5] + [q for p in INTERVALS for q in (0.5 - p / 200.0, 0.5 + p / 200.0)]
    v = weighted_quantiles(lat, w, qs)
    out = {
        "bins_lat_deg": [round(float(e), 10) for e in edges],
        "probability": [float(p) for p in prob],
        "median_lat_deg": v[0],
    }
    for i, p in enumerate(INTERVALS):
        out[f"interval_{p}_deg"] = [v[1 + 2 * i], v[2 + 2 * i]]
    out["effective_points"] = float(1.0 / np.sum(w * w))
    return out


def cells_to_refine(mass: np.ndarray, share: float = 0.95, limit: int = 300) -> np.ndarray:
    """Indices of the cells that hold ``share`` of the mass, heaviest first (at most ``limit``)."""
    o = np.argsort(-np.asarray(mass, dtype=float), kind="stable")
    c = np.cumsum(np.asarray(mass)[o])
    k = int(np.searchsorted(c, share * c[-1])) + 1 if c.size else 0
    return o[: min(k, limit)]


def sibling_masks(chi2: np.ndarray, blocks: list[np.ndarray]) -> np.ndarray:
    """The axes along which each new child is halved next: where chi^2 changes by more than SPLIT_CHI2 over
    half its width, from it to its sibling along that axis (``blocks``: the split axes of each parent, whose
    2**k children are consecutive, the first split axis the most significant bit)."""
    out = np.zeros((chi2.size, len(PARAMS)), dtype=bool)
    start = 0
    for axes in blocks:
        k = len(axes)
        for c in range(2**k):
            for j, d in enumerate(axes):
                sib = start + (c ^ (1 << (k - 1 - j)))
                out[start + c, d] = abs(chi2[start + c] - chi2[sib]) / 2.0 > SPLIT_CHI2 or not np.isfinite(chi2[sib])
        start += 2**k
    return out
