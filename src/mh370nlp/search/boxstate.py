"""What the pipeline knows of a region box (:class:`BoxState`), the density's refined cells (:class:`Cells`), and
the content ids of the pipeline's tasks."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .boxgrid import BoxGrid


def content_id(*parts: Any) -> str:
    text = json.dumps(parts, sort_keys=True, default=lambda o: np.asarray(o).tolist())
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass
class Cells:
    """The density's cells of a region box beyond the grid points: refined children (parameters, corners)."""

    params: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    lo: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    hi: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    split: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), dtype=bool))  # the axes its parent split
    values: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.params.shape[0])


@dataclass
class BoxState:
    """What the pipeline knows of a region box: every evaluated grid point, the region's waves, the exact
    values of the verified points, and the density's refinements."""

    grid: BoxGrid
    strides: dict[str, int]
    screen_flat: np.ndarray
    values: dict[str, np.ndarray] = field(default_factory=dict)
    evaluated: np.ndarray | None = None  # by the screen's integrator (screen or region)
    from_screen: np.ndarray | None = None
    waves: list[int] = field(default_factory=list)
    closed: bool = False
    exact: dict[str, np.ndarray] = field(default_factory=dict)
    exact_flat: np.ndarray | None = None
    replaced: np.ndarray | None = None  # grid points whose cell the density refined into children
    children: Cells = field(default_factory=Cells)
    rounds: list[dict] = field(default_factory=list)
    density_done: bool = False
    pending_round: dict | None = None

    def __post_init__(self) -> None:
        n = self.grid.size
        self.evaluated = np.zeros(n, dtype=bool)
        self.from_screen = np.zeros(n, dtype=bool)
        self.replaced = np.zeros(n, dtype=bool)
