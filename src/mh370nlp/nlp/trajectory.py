"""A solved (or evaluated) trajectory in numbers: its state at any time, its descent, when its fuel runs out.

:class:`Trajectory` wraps the node states of an :class:`~mh370nlp.nlp.transcription.NlpResult` (fixed nodes and
powered tail to fuel exhaustion; the fitted descent) and integrates between nodes with the NLP's own interval
functions, so every reported position is the transcription's, not an interpolation of it.  The descent is
continued past the fit to the sea (the end point E).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .glide import Glide
from .timegrid import node_before
from .transcription import NlpResult, TrajectoryNLP


@dataclass
class Trajectory:
    """The numbers of one run of ``nlp``: parameters, powered nodes to exhaustion, and the descent to the sea."""

    nlp: TrajectoryNLP
    result: NlpResult
    glide: Glide = field(init=False)
    powered_t_s: np.ndarray = field(init=False)
    powered_x: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        res, grid = self.result, self.nlp.time_grid
        self.powered_t_s = np.concatenate([grid.nodes_s, grid.tail_nodes_s(res.t_ex_s)])
        self.powered_x = np.hstack([res.nodes_x, res.tail_x])
        self.glide = self._descent()

    def _descent(self) -> Glide:
        """The fitted descent's nodes, continued to the sea."""
        res, nlp = self.result, self.nlp
        glide = nlp.glide(res.x_ex, self.params, res.t_ex_s)
        if not res.descent_x.shape[1]:
            return glide
        t_d = nlp.time_grid.descent_nodes_s(res.t_ex_s)
        rest = nlp.glide(None, self.params, float(t_d[-1]), q=glide.q, g_from=res.descent_x[:, -1])
        return Glide(
            glide.q,
            np.concatenate([[res.t_ex_s], t_d, rest.t_s[1:]]),
            np.hstack([glide.x[:, :1], res.descent_x, rest.x[:, 1:]]),
        )

    # ----------------------------------------------------------------------------------- views
    @property
    def params(self) -> np.ndarray:
        return self.result.params

    @property
    def named_params(self) -> dict:
        return self.nlp.model.named(list(self.params))

    @property
    def t_ex_s(self) -> float:
        return self.result.t_ex_s

    @property
    def t7_s(self) -> float:
        return self.nlp.time_grid.t7_s

    @property
    def x_ex(self) -> np.ndarray:
        return self.result.x_ex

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
        """When the descent reaches the sea (the end point E)."""
        return float(self.glide.t_s[-1])

    # --------------------------------------------------------------------------------- states
    def state_at(self, t_s: float) -> np.ndarray:
        """Powered-flight state at any time from the start to fuel exhaustion, from the node before it."""
        k = node_before(self.powered_t_s, t_s)
        x = self.powered_x[:, k]
        dt = t_s - self.powered_t_s[k]
        if dt <= 1e-9:
            return x.copy()
        nsub = self.nlp.time_grid.steps_per_interval
        return np.array(self.nlp.F(x, self.params, self.powered_t_s[k], dt / nsub)).ravel()

    def glide_at(self, t_s: float) -> np.ndarray:
        """Descent state (lat_deg, lon_deg, h_m, dist_m) at any time of the descent."""
        k = node_before(self.glide.t_s, t_s)
        g = self.glide.x[:, k]
        dt = t_s - self.glide.t_s[k]
        if dt <= 1e-9:
            return g.copy()
        return np.array(self.nlp.G(g, self.glide.q, self.glide.t_s[k], dt / self.nlp.glide_substeps)).ravel()

    def point_at(self, t_s: float) -> np.ndarray:
        """(lat_deg, lon_deg) at any time: powered before exhaustion, descending after."""
        return (self.state_at(t_s) if t_s <= self.t_ex_s + 1e-6 else self.glide_at(t_s))[:2]

    def extend(self, t_to: float) -> np.ndarray:
        """The powered flight continued beyond exhaustion to ``t_to`` (to find when the fuel runs out)."""
        nsub, h_max = self.nlp.time_grid.steps_per_interval, self.nlp.opt.max_step_s
        x, t = self.x_ex.copy(), self.t_ex_s
        while t < t_to - 1e-9:
            dt = min(nsub * h_max, t_to - t)
            x = np.array(self.nlp.F(x, self.params, t, dt / nsub)).ravel()
            t += dt
        return x

    def fuel_exhaustion_s(self) -> float:
        """Time (s after the epoch) at which the modelled fuel reaches zero."""
        from scipy.optimize import brentq  # here, not at the top: a cost to every process (docs/performance.md)

        f_ex = float(self.x_ex[3])
        if abs(f_ex) < 1e-9:
            return self.t_ex_s
        if f_ex < 0:
            fuel = self.powered_x[3]
            k = int(np.argmax(fuel <= 0.0))
            a, b = self.powered_t_s[max(k - 1, 0)], self.powered_t_s[k]
            return brentq(lambda t: self.state_at(t)[3], a, b, xtol=0.01)
        # fuel left at exhaustion: fly on (winds clamped to the grid) until it runs out
        nsub = self.nlp.time_grid.steps_per_interval
        burn_t = -float(self.nlp.F(self.x_ex, self.params, self.t_ex_s, 1.0)[3] - f_ex)  # t per nsub s of flight
        guess = f_ex / max(burn_t / nsub, 1e-9)
        t_hi = self.t_ex_s + 1.5 * guess + 600.0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return brentq(lambda t: self.extend(t)[3], self.t_ex_s, t_hi, xtol=0.01)

    def glide_locus(self, turn_rates_deg_s) -> list[tuple[float, Glide]]:
        """(turn rate, descent) for each constant turn rate of the locus E*: the same descent from exhaustion."""
        return [
            (float(r), self.nlp.glide(self.x_ex, self.params, self.t_ex_s, turn_rate_deg_s=r)) for r in turn_rates_deg_s
        ]

    def calm_points(self):
        """The observations' points for the same parameters with the wind switched off (temperature kept)."""
        X, XT, GD, q = self.nlp.simulate(self.params, self.t_ex_s, calm=True)
        return self.nlp.points_of(self.params, X, XT, GD, q)
