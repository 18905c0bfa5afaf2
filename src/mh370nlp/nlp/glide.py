"""The unpowered descent after the fit, to the sea: the end point E (and the turning glides of the locus E*).

The descent's dynamics are the flight model's (:meth:`~mh370nlp.models.dynamics.FlightModel.glide_rates`); here it
is integrated in numbers with the NLP's RK4 function builder, in intervals of ``interval_s`` (the reported nodes),
until the sea: at a given time for the paper's descent (its sink rate was chosen for that), or where the height
crosses zero for the best-glide descent (the last partial interval found by root search).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import SolveError


@dataclass(frozen=True)
class Glide:
    """A descent in numbers: its parameters ``q`` (see FlightModel.glide_rates), node times and states (4, n)."""

    q: np.ndarray
    t_s: np.ndarray
    x: np.ndarray

    @property
    def end(self) -> np.ndarray:
        return self.x[:, -1]

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])


def glide_to_sea(
    G, nsub: int, descent: str, g0, q, t0: float, t_sea: float | None, *, interval_s: float, max_s: float
) -> Glide:
    """Integrate ``G`` (``nsub`` RK4 steps per call) from ``g0`` at ``t0`` to the sea.

    ``descent`` is ``"paper"`` (the sea at ``t_sea``) or ``"best-glide"`` (where h crosses 0, within ``max_s``)."""
    q = np.asarray(q, dtype=float)

    def advance(g, t, dt):
        return np.array(G(g, q, t, dt / nsub)).ravel()

    g, t = np.asarray(g0, dtype=float), float(t0)
    times, states = [t], [g]
    if descent == "paper":
        n = max(1, math.ceil((t_sea - t) / interval_s - 1e-9)) if t_sea > t else 0
        for _ in range(n):
            dt = min(interval_s, t_sea - t)
            g, t = advance(g, t, dt), t + dt
            times.append(t), states.append(g)
        states[-1] = states[-1].copy()
        states[-1][2] = 0.0  # the rounding of the last step: the descent ends at the surface
        return Glide(q, np.array(times), np.array(states).T)
    while g[2] > 0.0:
        if t - t0 > max_s:
            raise SolveError(f"the best-glide descent has not reached the sea {max_s / 3600:g} h after it began")
        g_next = advance(g, t, interval_s)
        if g_next[2] > 0.0:
            g, t = g_next, t + interval_s
        else:  # the last, partial interval: where the descent reaches h = 0
            from scipy.optimize import brentq  # here: a cost to every process (docs/performance.md)

            dt = brentq(lambda d, g0_=g, t0_=t: advance(g0_, t0_, d)[2], 0.0, interval_s, xtol=1e-3)
            g, t = advance(g, t, dt), t + dt
            g[2] = 0.0
        times.append(t), states.append(g)
    return Glide(q, np.array(times), np.array(states).T)
