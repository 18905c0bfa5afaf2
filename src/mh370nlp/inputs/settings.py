"""What a solve and a search take from a problem, in internal names: bounds, axes and the sweep's settings.

These are small immutable records derived from the validated problem (:class:`mh370nlp.inputs.model.Problem`
builds them as cached properties); the problem file's keys and defaults are declared in the model only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

PARAMS = ("ttt_min", "tk_deg", "speed", "fl")  # the four decision variables every hypothesis has (internal names)


@dataclass(frozen=True)
class Bound:
    """The bounds of one decision variable: ``lower <= start <= upper``; ``free = False`` holds it fixed."""

    lower: float
    upper: float
    free: bool = True
    start: float | None = None


def axis_values(lower: float, upper: float, step: float):
    """The values ``lower, lower + step, ...`` up to ``upper`` inclusive, never beyond it (rounded to 1e-10, so
    that a step that is not a binary fraction lands on its decimal values)."""
    import numpy as np

    n = math.floor((upper - lower) / step + 1e-9) + 1
    return np.round(lower + step * np.arange(n), 10)


@dataclass(frozen=True)
class Axis:
    """One axis of a start grid: lower..upper (inclusive) in steps of ``step``."""

    lower: float
    upper: float
    step: float

    def values(self):
        """The axis values; never beyond ``upper`` (a file's step divides the range: the model checks it)."""
        return axis_values(self.lower, self.upper, self.step)


@dataclass(frozen=True)
class SweepSettings:
    """The start grid of ``mh370nlp sweep`` and how optima are grouped.

    ``starts`` maps a box name to its axes (internal names: ttt_min, tk_deg, speed, fl); ``boxes`` lists the
    boxes a default sweep runs.  Two optima are the same solution when every parameter agrees within
    ``cluster_tol``.  ``bounds`` overrides the NLP bounds of [parameters] for the sweep (e.g. TK over all
    tracks, unwrapped: 111..471 deg covers both turn directions).  Every field comes from the problem's [sweep] and
    [search] (the keys and their defaults: :class:`mh370nlp.inputs.sections.Sweep`)."""

    starts: dict[str, dict[str, Axis]]
    boxes: tuple[str, ...]
    cluster_tol: dict[str, float]
    bounds: dict[str, Bound]
    threshold_km: float
    timeout_s: float
    retries: int
    region: tuple[str, ...]
    screen_steps: dict[str, float | None]  # None: the default stride of the box
    screen_step_s: float
    basin_km: float
    density_bin_deg: float
    density_tol_deg: float
    screen: dict[str, dict[str, Axis]]
