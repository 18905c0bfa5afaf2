"""The time grid of the shooting transcription: pure numbers, known before any symbolic graph is built.

The events are the radar fix t0, every observation the objective uses, and t7.  Each stretch between two
events is cut into shooting intervals of equal length, at most ``steps_per_interval * max_step_s`` long; an
interval is integrated with ``steps_per_interval`` RK4 steps, so no step is longer than ``max_step_s`` (10 s by
default, as in the optimal-search paper).  The NLP (:mod:`mh370nlp.nlp.transcription`) and the vectorised grid search
(:mod:`mh370nlp.search.grid`) integrate on the same :class:`TimeGrid`, so a grid point's trajectory is the
NLP's forward simulation of that point.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def event_nodes(events_s: Sequence[float], max_interval_s: float) -> tuple[np.ndarray, list[int]]:
    """Node times covering the sorted, distinct event times, and the node index of each distinct event."""
    ev = np.unique(np.asarray(events_s, dtype=float))
    nodes = [ev[0]]
    index = [0]
    for a, b in zip(ev[:-1], ev[1:], strict=True):
        k = max(1, math.ceil((b - a) / max_interval_s - 1e-9))
        nodes.extend(a + (b - a) * (np.arange(1, k + 1) / k))
        index.append(len(nodes) - 1)
    return np.array(nodes), index


@dataclass(frozen=True, eq=False)
class TimeGrid:
    """Shooting nodes from the start to t7 (s after 2014-03-07T00Z).

    ``obs_node[i]`` is the node of the i-th observation time given to :meth:`build` (in that order)."""

    nodes_s: np.ndarray
    steps_per_interval: int
    obs_node: tuple[int, ...]
    t7_s: float

    @classmethod
    def build(
        cls,
        t0_s: float,
        obs_times_s: Sequence[float],
        t7_s: float,
        *,
        max_step_s: float,
        steps_per_interval: int,
    ) -> TimeGrid:
        events = [t0_s, *obs_times_s, t7_s]
        nodes, ev_index = event_nodes(events, steps_per_interval * max_step_s)
        ev_times = np.unique(np.asarray(events, dtype=float))
        obs_node = tuple(ev_index[int(np.searchsorted(ev_times, t))] for t in obs_times_s)
        nodes.setflags(write=False)
        return cls(nodes, int(steps_per_interval), obs_node, float(t7_s))

    # ----------------------------------------------------------------------------------- views
    @property
    def n_intervals(self) -> int:
        return len(self.nodes_s) - 1

    @property
    def t0_s(self) -> float:
        return float(self.nodes_s[0])

    @property
    def step_s(self) -> np.ndarray:
        """RK4 step of each shooting interval (s)."""
        return np.diff(self.nodes_s) / self.steps_per_interval

    @property
    def rk4_steps(self) -> int:
        return self.n_intervals * self.steps_per_interval

    @property
    def max_step_s(self) -> float:
        return float(np.max(self.step_s))

    def interval_before(self, t_s: float) -> int:
        """Index of the node at or before ``t_s`` (clipped to the grid)."""
        return node_before(self.nodes_s, t_s)


def node_before(nodes: np.ndarray, t_s: float) -> int:
    """Index of the node of ascending ``nodes`` at or before ``t_s`` (clipped to them)."""
    return int(np.clip(np.searchsorted(nodes, t_s, side="right") - 1, 0, len(nodes) - 1))
