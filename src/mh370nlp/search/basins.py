"""Basins of the screen: where the NLP is started, once per basin.

A basin is a connected set of screen points (neighbours differ by at most one screen step in every axis,
diagonals included) with epsilon <= ``sweep.basin_km``.  Its best point -- the least of the NLP's own objective
as the screen estimates it: epsilon^2 (or chi^2 for the objectives ``"bto"``/``"bto+bfo"``) plus the fuel term
of the problem's fuel setting (the soft weight, a large weight for a hard constraint, none when off) -- is
where the NLP polishes it.

Before any NLP is spent:

- a basin whose best point's trajectory leaves the weather grid is labelled ``outside-weather`` (the northern
  family with the shipped grid, which ends at 15 N);
- a basin of a ``[sweep.screen]`` box the cell of one of whose points overlaps a region box is ``merged`` into
  it: the region box is screened at a finer spacing, and its own basins are polished instead.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..inputs.problem import PARAMS
from .boxgrid import BoxGrid

POLISH = "polish"
OUTSIDE = "outside-weather"
MERGED = "merged"
HARD_FUEL_WEIGHT_PER_T2 = 1.0e4  # km^2 per t^2: a hard constraint's stand-in when choosing where to start


@dataclass
class Basin:
    """One basin of a screened box: its best point (internal names), its size and what becomes of it."""

    box: str
    best: dict[str, float]
    epsilon_km: float
    objective: float
    size: int
    min_epsilon_km: float
    ranges: dict[str, tuple[float, float]]
    left_grid: int
    status: str = POLISH
    merged_into: str | None = None
    fuel_error_s: float | None = None
    region: bool = False
    members: list[int] = field(default_factory=list)  # flat indices of its screen points in its box's grid
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def id(self) -> str:
        key = json.dumps({"box": self.box, "best": {k: round(self.best[k], 9) for k in PARAMS}}, sort_keys=True)
        return hashlib.sha256(key.encode()).hexdigest()[:16]

    def to_dict(self, speed_key: str) -> dict[str, Any]:
        name = {"speed": speed_key}
        return {
            "id": self.id,
            "box": self.box,
            "status": self.status,
            "merged_into": self.merged_into,
            "best": {name.get(k, k): v for k, v in self.best.items()},
            "epsilon_km": self.epsilon_km,
            "min_epsilon_km": self.min_epsilon_km,
            "screen_points": self.size,
            "left_grid": self.left_grid,
            "fuel_error_s": self.fuel_error_s,
            "ranges": {name.get(k, k): list(v) for k, v in self.ranges.items()},
            **self.extra,
        }


def start_objective(values: dict[str, np.ndarray], objective: str, fuel: str, soft_weight: float) -> np.ndarray:
    """The screen's estimate of the NLP's objective at each point (see the module doc)."""
    base = values["epsilon_km"] ** 2 if objective == "arc-distance" else values["chi2"]
    fuel_t = values["fuel_t7_kg"] / 1000.0
    weight = {"soft": soft_weight, "hard": HARD_FUEL_WEIGHT_PER_T2}.get(fuel, 0.0)
    with np.errstate(invalid="ignore"):
        return base + weight * fuel_t * fuel_t


def find_basins(
    grid: BoxGrid,
    sub_shape: tuple[int, ...],
    values: dict[str, np.ndarray],
    objective: np.ndarray,
    basin_km: float,
    *,
    region: bool,
) -> list[Basin]:
    """The basins of a screened box: ``values`` per point of its screen (C order of a subgrid of shape
    ``sub_shape``, with ``values["flat"]`` the points' flat indices in ``grid``), best first."""
    from scipy import ndimage

    eps = np.asarray(values["epsilon_km"], dtype=float).reshape(sub_shape)
    with np.errstate(invalid="ignore"):
        mask = np.isfinite(eps) & (eps <= basin_km)
    labels, n = ndimage.label(mask, structure=np.ones((3,) * eps.ndim, dtype=bool))
    flat_lab = labels.ravel()
    obj = np.where(np.isfinite(objective), objective, np.inf)
    pts = grid.points(values["flat"])
    out = []
    for lab in range(1, n + 1):
        members = np.flatnonzero(flat_lab == lab)
        best = int(members[np.argmin(obj[members])])
        out.append(
            Basin(
                box=grid.name,
                best={k: float(pts[k][best]) for k in PARAMS},
                epsilon_km=float(values["epsilon_km"][best]),
                objective=float(obj[best]),
                size=int(members.size),
                min_epsilon_km=float(np.nanmin(values["epsilon_km"][members])),
                ranges={k: (float(pts[k][members].min()), float(pts[k][members].max())) for k in PARAMS},
                left_grid=int(np.count_nonzero(np.asarray(values["left_grid"])[members])),
                status=OUTSIDE if bool(values["left_grid"][best]) else POLISH,
                fuel_error_s=_finite(values["fuel_error_s"][best]),
                region=region,
                members=[int(i) for i in np.asarray(values["flat"])[members]],
            )
        )
    return sorted(out, key=lambda b: (b.objective, b.id))


def merge_into_regions(basins: list[Basin], grids: dict[str, BoxGrid], region_boxes: list[str]) -> None:
    """Mark a basin of a screen box as merged when the cell of one of its points overlaps a region box (in
    place): the region box's own, finer screen holds that valley."""
    for b in basins:
        if b.region or b.status != POLISH:
            continue
        lo, hi = grids[b.box].cells(b.members)
        for r in region_boxes:
            bounds = grids[r].bounds
            inside = np.ones(lo.shape[0], dtype=bool)
            for d, k in enumerate(PARAMS):
                inside &= (lo[:, d] <= bounds[k][1]) & (hi[:, d] >= bounds[k][0])
            if inside.any():
                b.status, b.merged_into = MERGED, r
                break


def _finite(v) -> float | None:
    v = float(v) if v is not None else float("nan")
    return v if np.isfinite(v) else None
