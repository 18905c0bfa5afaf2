"""A solved (or evaluated) trajectory in numbers: its state at any time, its glide, when its fuel runs out.

:class:`Trajectory` wraps the node states of an :class:`~mh370nlp.nlp.transcription.NlpResult` and integrates
between nodes with the NLP's own interval functions (``F`` for the powered flight, ``G`` for the glide), so every
reported position is the transcription's, not an interpolation of it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from .timegrid import node_before
from .transcription import Glide, NlpResult, TrajectoryNLP


@dataclass
class Trajectory:
    """The numbers of one run of ``nlp``: parameters, node states, and the glide from t7 to the sea."""

    nlp: TrajectoryNLP
    result: NlpResult
    glide: Glide = field(init=False)

    def __post_init__(self) -> None:
        self.glide = self.nlp.glide(self.x7, self.params)

    # ----------------------------------------------------------------------------------- views
    @property
    def params(self) -> np.ndarray:
        return self.result.params

    @property
    def nodes_t_s(self) -> np.ndarray:
        return self.nlp.time_grid.nodes_s

    @property
    def nodes_x(self) -> np.ndarray:
        return self.result.nodes_x

    @property
    def glide_t_s(self) -> np.ndarray:
        return self.glide.t_s

    @property
    def glide_x(self) -> np.ndarray:
        return self.glide.x

    @property
    def glide_q(self) -> np.ndarray:
        return self.glide.q

    @property
    def t_end_s(self) -> float:
        """When the glide reaches the sea (the end point E)."""
        return float(self.glide.t_s[-1])

    @property
    def t7_s(self) -> float:
        return self.nlp.time_grid.t7_s

    @property
    def x7(self) -> np.ndarray:
        return self.result.nodes_x[:, -1]

    # --------------------------------------------------------------------------------- states
    def state_at(self, t_s: float) -> np.ndarray:
        """Powered-flight state at any time in [t0, t7], integrated from the node before it."""
        grid = self.nlp.time_grid
        k = grid.interval_before(t_s)
        x = self.nodes_x[:, k]
        dt = t_s - grid.nodes_s[k]
        if dt <= 1e-9:
            return x.copy()
        return np.array(self.nlp.F(x, self.params, grid.nodes_s[k], dt / grid.steps_per_interval)).ravel()

    def glide_at(self, t_s: float) -> np.ndarray:
        """Glide state (lat_deg, lon_deg, h_m, dist_m) at any time of the glide."""
        k = node_before(self.glide.t_s, t_s)
        g = self.glide.x[:, k]
        dt = t_s - self.glide.t_s[k]
        if dt <= 1e-9:
            return g.copy()
        return np.array(self.nlp.G(g, self.glide.q, self.glide.t_s[k], dt / self.nlp.glide_substeps)).ravel()

    def extend(self, t_to: float) -> np.ndarray:
        """The powered flight continued beyond t7 to ``t_to`` (to find when the fuel runs out)."""
        grid = self.nlp.time_grid
        nsub, h_max = grid.steps_per_interval, self.nlp.opt.max_step_s
        x, t = self.x7.copy(), self.t7_s
        while t < t_to - 1e-9:
            dt = min(nsub * h_max, t_to - t)
            x = np.array(self.nlp.F(x, self.params, t, dt / nsub)).ravel()
            t += dt
        return x

    def fuel_exhaustion_s(self) -> float:
        """Time (s after the epoch) at which the modelled fuel reaches zero."""
        f7 = float(self.x7[3])
        if abs(f7) < 1e-9:
            return self.t7_s
        if f7 < 0:
            fuel = self.nodes_x[3]
            k = int(np.argmax(fuel <= 0.0))
            a, b = self.nodes_t_s[max(k - 1, 0)], self.nodes_t_s[k]
            return brentq(lambda t: self.state_at(t)[3], a, b, xtol=0.01)
        # fuel left at t7: fly on (winds clamped to the grid) until it runs out
        grid = self.nlp.time_grid
        burn_t = -float(self.nlp.F(self.x7, self.params, self.t7_s, 1.0)[3] - f7)  # t per nsub seconds of flight
        guess = f7 / max(burn_t / grid.steps_per_interval, 1e-9)
        t_hi = self.t7_s + 1.5 * guess + 600.0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return brentq(lambda t: self.extend(t)[3], self.t7_s, t_hi, xtol=0.01)

    def glide_locus(self, turn_rates_deg_s) -> list[tuple[float, Glide]]:
        """(turn rate, glide) for each constant turn rate of the locus E* (the same descent)."""
        return [(float(r), self.nlp.glide(self.x7, self.params, turn_rate_deg_s=r)) for r in turn_rates_deg_s]

    def calm_nodes(self) -> np.ndarray:
        """Node states of the same parameters with the wind switched off (temperature kept)."""
        return self.nlp.simulate(self.params, calm=True)
