"""The consistent region of a box: every point of the box's grid with epsilon <= threshold, found from the screen
without evaluating the whole box.

1. Prediction.  The arc distances d_i of the screen's points are smooth in the parameters, so they are
   interpolated (multilinear in index space, :meth:`BoxGrid.interpolate`) to every point of the grid; the
   predicted epsilon is the norm of the interpolated d.  The first wave evaluates every point predicted within
   ``threshold + PREDICTION_MARGIN_KM``.
2. Flood fill.  Each further wave evaluates the unevaluated face neighbours (one step along one axis) of the
   consistent points, until there are none: the region is closed -- every consistent point's neighbours have
   been evaluated.
3. Verification.  The points within ``threshold + VERIFY_MARGIN_KM`` of the screen's integrator are evaluated
   again with the NLP's own (:mod:`mh370nlp.search.screen`); their epsilon decides, and is the one reported.
"""

from __future__ import annotations

import numpy as np

from .boxgrid import BoxGrid

PREDICTION_MARGIN_KM = 10.0  # the first wave: predicted epsilon within threshold + this
VERIFY_MARGIN_KM = 0.5  # the screen integrator's epsilon is within 0.11 km of the NLP's on pleter2016's box


def predicted_epsilon(grid: BoxGrid, strides: dict[str, int], d_screen: np.ndarray) -> np.ndarray:
    """Epsilon at every grid point from the screen's arc distances (``d_screen``: (n_screen, arcs) in the C
    order of the subgrid of ``strides``)."""
    sub = tuple(idx.size for idx in grid.subgrid_indices(strides))
    d = np.asarray(d_screen, dtype=float).reshape(sub + (-1,))
    dp = grid.interpolate(strides, d)
    return np.sqrt(np.sum(dp * dp, axis=-1))


def first_wave(predicted: np.ndarray, evaluated: np.ndarray, threshold_km: float) -> np.ndarray:
    """Flat indices of the unevaluated points predicted within ``threshold_km + PREDICTION_MARGIN_KM``."""
    with np.errstate(invalid="ignore"):
        want = (predicted.ravel() <= threshold_km + PREDICTION_MARGIN_KM) & ~evaluated.ravel()
    return np.flatnonzero(want)


def next_wave(grid: BoxGrid, epsilon: np.ndarray, evaluated: np.ndarray, threshold_km: float) -> np.ndarray:
    """Flat indices of the unevaluated face neighbours of the consistent points (empty: the region is closed)."""
    with np.errstate(invalid="ignore"):
        cons = np.flatnonzero(evaluated.ravel() & (epsilon.ravel() <= threshold_km))
    if cons.size == 0:
        return cons
    nb = grid.face_neighbours(cons)
    return nb[~evaluated.ravel()[nb]]


def to_verify(epsilon: np.ndarray, evaluated: np.ndarray, threshold_km: float) -> np.ndarray:
    """Flat indices of the evaluated points within ``threshold_km + VERIFY_MARGIN_KM``."""
    with np.errstate(invalid="ignore"):
        return np.flatnonzero(evaluated.ravel() & (epsilon.ravel() <= threshold_km + VERIFY_MARGIN_KM))
