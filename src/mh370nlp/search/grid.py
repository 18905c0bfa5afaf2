"""Complete search of a problem file's box: the forward model at every grid point, vectorised in NumPy.

The baseline the NLP is measured against (``mh370nlp sweep --method grid``): the optimal-search paper's
42 240-trajectory refined grid, integrated with **the NLP's own physics and transcription**:

* the rates are :meth:`FlightModel.rates <mh370nlp.dynamics.FlightModel.rates>` called with NumPy arrays of
  shape ``(n,)`` -- one trajectory per element -- where the NLP passes CasADi symbols;
* the integrator is :func:`mh370nlp.models.integrate.rk4` over the node times and step sizes of the
  :class:`~mh370nlp.transcription.TrajectoryNLP` built for the problem (``t_nodes``, ``_h``,
  ``steps_per_interval``): a grid point's node states are the NLP's forward simulation of that point;
* the start state is the NLP's (:meth:`TrajectoryNLP.start_state`: fuel from the 17:07 -> 18:22 bookkeeping
  for the FL and speed);
* the arc distances are :func:`mh370nlp.bto.arc_distance_m` at the fitted nodes (``obs_node``).

Weather.  The NLP's graph clamps every weather input to the grid box; so does the search (the policy of
``weather.with_policy("clamp")``, without its warnings), and it records per trajectory whether any lookup
was clamped (``left_grid``).  Two evaluations of the same piecewise-multilinear interpolant:

``weather_eval="uvt"``
    :meth:`WeatherGrid.uvt` of the clamping copy, once per RK4 stage for all trajectories of a chunk
    (the 4-D multilinear kernel, :mod:`mh370nlp.core.multilinear`: about 0.3 us per point).
``weather_eval="fast"`` (the default; ``method="linear"`` grids only, smooth grids use ``uvt``)
    the same kernel, partially evaluated.  A chunk flies at one flight level (one pressure) and each RK4 stage
    is at one time, so :meth:`WeatherGrid.at_pressure` fixes ln p once per chunk and ``.fix("time", t)`` the
    time once per stage (a table of a few thousand numbers); each trajectory then needs a bilinear lookup
    by the same kernel code.  A multilinear interpolant is separable, so this is the same function to
    rounding (the tests compare it with ``uvt``).

Fuel error of a grid point: (fuel at t7) / (burn rate at t7), the linear extrapolation from the t7 state;
the :class:`~mh370nlp.solution.Solution` of a consistent point (:meth:`GridResult.solutions`) computes it
exactly.
"""

from __future__ import annotations

import json
import multiprocessing
import time
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.constants import KT_M_S
from ..core.errors import Mh370Error
from ..inputs.problem import PARAMS, Problem
from ..models.atmosphere import isa_pressure_hpa_from_fl
from ..models.integrate import rk4
from ..nlp.objective import cruise_point
from ..nlp.solver import open_problem_weather
from ..nlp.timegrid import TimeGrid
from ..weather import WeatherGrid
from .likelihood import Likelihood

AXIS_NAMES = PARAMS  # ("ttt_min", "tk_deg", "speed", "fl"): the axis order of the 4-D grid and its flat index
WEATHER_EVALS = ("fast", "uvt")
_ARRAYS = (
    "ttt_min",
    "tk_deg",
    "speed",
    "fl",
    "epsilon_km",
    "d_km",
    "fuel_t7_kg",
    "fuel_error_s",
    "lat_deg",
    "lon_deg",
    "gs_kt",
    "left_grid",
)
_PER_POINT = _ARRAYS[4:]  # what the evaluator returns per trajectory


# ----------------------------------------------------------------------------------------- weather
class _ChunkWeather:
    """The weather as :class:`FlightModel` sees it while one chunk is integrated.

    Duck-types :meth:`WeatherGrid.uvt`: clamps to the grid box like ``weather.with_policy("clamp")`` (without
    the warning), ORs each trajectory's out-of-box flag into ``left`` and times itself (``seconds``).  A chunk at
    one flight level fixes ln p once and time once per RK4 stage (a bilinear lookup per trajectory); a chunk of
    several flight levels fixes time once per stage (a trilinear lookup in ln p, lat, lon per trajectory)."""

    def __init__(self, weather: WeatherGrid, n: int, p_hpa, mode: str):
        self.weather = weather
        self.clamp = weather.with_policy("clamp")
        self.n = n
        self.left = np.zeros(n, dtype=bool)
        self.seconds = 0.0
        linear = mode == "fast" and weather.method == "linear"
        self.p_hpa = float(p_hpa) if np.ndim(p_hpa) == 0 else np.asarray(p_hpa, dtype=float)
        self.fast = linear and np.ndim(p_hpa) == 0
        self.mixed = linear and np.ndim(p_hpa) == 1 and np.size(p_hpa) == n
        self._t_key: float | None = None
        if self.fast:
            self._at_p = weather.at_pressure(self.p_hpa)  # (time, lat, lon), or (lat, lon) for one analysis
        elif self.mixed:
            self._at_p = weather.kernel()  # (time, ln p, lat, lon): ln p in hPa, clamped (as at_pressure)
            self._lnp = np.log(np.clip(self.p_hpa, *weather.pressures_hpa[[0, -1]]))
        self._at_t = self._at_p if (self.fast or self.mixed) else None

    def _field_at(self, t_s: float):
        """The kernel at time ``t_s`` (and the chunk's pressure).  The last one is kept: RK4's two midpoint
        stages share their time."""
        if t_s != self._t_key and "time" in self._at_p.names:
            self._at_t = self._at_p.fix("time", t_s)
            self._t_key = t_s
        return self._at_t

    # -- the interface FlightModel uses
    def uvt(self, t_s, p_hpa, lat_deg, lon_deg):
        t0 = time.perf_counter()
        lat, lon = np.asarray(lat_deg, dtype=float), np.asarray(lon_deg, dtype=float)
        if self.fast:
            same_p = np.ndim(p_hpa) == 0 and float(p_hpa) == self.p_hpa
        else:  # the model recomputes the chunk's pressures from its FLs: the same numbers
            same_p = self.mixed and np.shape(p_hpa) == (self.n,) and np.array_equal(p_hpa, self.p_hpa)
        if (self.fast or self.mixed) and np.ndim(t_s) == 0 and same_p and lat.shape == lon.shape == (self.n,):
            t = float(t_s)
            self.flag(t, self.p_hpa, lat, lon)
            field = self._field_at(t)
            u, v, tk = field(lat, lon) if self.fast else field(self._lnp, lat, lon)
        else:
            self.flag(t_s, p_hpa, lat, lon)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                u, v, tk = self.clamp.uvt(t_s, p_hpa, lat, lon)
        self.seconds += time.perf_counter() - t0
        return u, v, tk

    def flag(self, *coords) -> None:
        """OR the out-of-box test of points (t, p, lat, lon; broadcast to the chunk) into ``left``."""
        self.left |= self.weather.outside(*coords)  # broadcast to the chunk


# --------------------------------------------------------------------------------------- evaluator
class GridEvaluator:
    """The forward model of one problem in one weather field, for many trajectories at once.

    It integrates in NumPy on the problem's :class:`~mh370nlp.nlp.timegrid.TimeGrid` (the NLP's nodes and RK4
    steps), from the flight model's start state, and measures epsilon with the NLP's residuals
    (:class:`~mh370nlp.nlp.solver.FitSetup`); no NLP is built.
    """

    def __init__(
        self, problem: Problem, weather: WeatherGrid, *, weather_eval: str = "fast", time_grid: TimeGrid | None = None
    ):
        """``time_grid`` replaces the NLP's time grid (a coarser integration of the same physics: see
        :func:`mh370nlp.search.screen.screen_time_grid`); it must have a node at every observation of the fit."""
        from ..nlp.solver import FitSetup

        if weather_eval not in WEATHER_EVALS:
            raise ValueError(f"weather_eval must be one of {WEATHER_EVALS}, not {weather_eval!r}")
        t = time.perf_counter()
        self.problem = problem
        self.weather = weather
        self.weather_eval = weather_eval
        self.setup = FitSetup(problem)
        self.model = self.setup.model
        self.time_grid = self.setup.time_grid if time_grid is None else time_grid
        if len(self.time_grid.obs_node) != len(self.setup.observations):
            raise ValueError("the time grid has no node for some observation of the fit")
        self.likelihood = Likelihood(self.setup)
        # epsilon is over the arcs fitted by BTO (a BFO-only observation of "bto+bfo" has no arc)
        fit = [(o, k) for o, k in zip(self.setup.observations, self.time_grid.obs_node, strict=True) if o.fits_bto]
        self.obs = [o for o, _ in fit]
        self.obs_node = [k for _, k in fit]
        self.arc_names = tuple(o.name for o in self.obs)
        self.t7_s = self.time_grid.t7_s
        self.flight_time_s = self.t7_s - float(self.model.t_radar_s)
        self.setup_s = time.perf_counter() - t

    @property
    def rk4_steps(self) -> int:
        return self.time_grid.rk4_steps

    def evaluate(self, ttt_min, tk_deg, speed, fl) -> dict[str, Any]:
        """Integrate the trajectories ``(ttt_min[i], tk_deg[i], speed[i], fl[i])`` (1-D arrays; ``fl`` may be
        one number for all).

        Returns a dict of arrays: ``epsilon_km`` (n,), ``d_km`` (n, arcs), ``lat_deg``/``lon_deg``/``gs_kt``
        at the fitted handshakes (n, arcs), ``fuel_t7_kg``, ``fuel_error_s``, ``left_grid``, ``chi2`` (the
        likelihood's, :class:`Likelihood`), ``lat7_deg``/``lon7_deg`` (the state at t7) (n,); and
        ``weather_s`` (time in the weather lookup) and ``seconds`` (all).  One flight level for all is the
        fast case (one pressure per chunk); several use the 4-D weather lookup."""
        t_all = time.perf_counter()
        ttt, tk, spd = (np.atleast_1d(np.asarray(a, dtype=float)).ravel() for a in (ttt_min, tk_deg, speed))
        n = ttt.size
        fls = np.unique(np.asarray(fl, dtype=float))
        if not (tk.size == n and spd.size == n) or (np.ndim(fl) and np.size(fl) != n):
            raise ValueError("ttt_min, tk_deg, speed (and fl, unless one number) must have the same length")
        # One FL as a Python float: the chunk's pressure is a scalar, so a lookup is at one (t, p)
        fl = float(fls[0]) if fls.size == 1 else np.asarray(fl, dtype=float).ravel()
        p = [ttt, tk, spd, fl]
        p_hpa = float(isa_pressure_hpa_from_fl(fl)) if fls.size == 1 else isa_pressure_hpa_from_fl(fl)
        wx = _ChunkWeather(self.weather, n, p_hpa, self.weather_eval)
        model = self.model
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            x0 = model.start_state(p, wx.clamp)  # the NLP's start state (its weather, clamped)
        wx.flag(model.t_radar_s, p_hpa, model.lat0_deg, model.lon0_deg)
        x = [np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() for v in x0]

        def f(t, xs):
            return model.rates(t, xs, p, wx)

        obs_all, nodes_all = self.setup.observations, self.time_grid.obs_node
        at_node: dict[int, list[int]] = {}
        for i, k in enumerate(nodes_all):
            at_node.setdefault(k, []).append(i)
        states_all: list = [None] * len(obs_all)  # the state at each observation's node
        for i in at_node.get(0, []):
            states_all[i] = x
        nodes, h, nsub = self.time_grid.nodes_s, self.time_grid.step_s, self.time_grid.steps_per_interval
        for k in range(len(nodes) - 1):
            x = rk4(f, nodes[k], x, h[k], nsub)  # returns new arrays: earlier states stay valid
            for i in at_node.get(k + 1, []):
                states_all[i] = x
        fuel7 = x[3]
        burn7 = -f(self.t7_s, x)[3]  # t/s at the t7 state
        states = [s for o, s in zip(obs_all, states_all, strict=True) if o.fits_bto]
        lat = np.stack([s[0] for s in states], axis=1)
        lon = np.stack([s[1] for s in states], axis=1)
        gs = np.stack(
            [model.flight_data(o.time_s, s, p, wx)["gs_m_s"] / KT_M_S for o, s in zip(self.obs, states, strict=True)],
            axis=1,
        )
        points = [cruise_point(model, o.time_s, x, p, wx) for o, x in zip(obs_all, states_all, strict=True)]
        d = np.stack(self.setup.residuals.arc_distances_km(points), axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            err_s = fuel7 / burn7
        chi2 = self.likelihood.chi2(points)
        return {
            "epsilon_km": np.sqrt(np.sum(d * d, axis=1)),
            "chi2": chi2,
            "lat7_deg": np.array(x[0], dtype=float),
            "lon7_deg": np.array(x[1], dtype=float),
            "d_km": d,
            "fuel_t7_kg": 1000.0 * fuel7,
            "fuel_error_s": err_s,
            "lat_deg": lat,
            "lon_deg": lon,
            "gs_kt": gs,
            "left_grid": wx.left.copy(),
            "weather_s": wx.seconds,
            "seconds": time.perf_counter() - t_all,
        }


# ------------------------------------------------------------------------------------------ result
@dataclass
class GridResult:
    """The forward model at N points: parameters, epsilon, arc distances and the state at each fitted arc.

    Arrays have length N (``d_km``, ``lat_deg``, ``lon_deg``, ``gs_kt``: (N, arcs), columns ``arc_names``).
    ``speed`` is Mach or TAS in kt (``speed_key``), ``tk_deg`` unwrapped as in the NLP.  A grid search also
    sets ``axes`` (each axis's values, in :data:`AXIS_NAMES` order); its point ``i`` is the C-order flat index
    of the 4-D grid ``np.meshgrid(*axes.values(), indexing="ij")``.  ``fuel_error_s`` is the linear
    extrapolation (fuel at t7 / burn rate at t7); ``left_grid`` marks trajectories clamped to the weather
    grid's edge somewhere.  ``meta``: problem, weather, timings."""

    ttt_min: np.ndarray
    tk_deg: np.ndarray
    speed: np.ndarray
    fl: np.ndarray
    epsilon_km: np.ndarray
    d_km: np.ndarray
    fuel_t7_kg: np.ndarray
    fuel_error_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    gs_kt: np.ndarray
    left_grid: np.ndarray
    arc_names: tuple[str, ...]
    wall_time_s: float
    axes: dict[str, np.ndarray] | None = None
    speed_key: str = "mach"
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.epsilon_km.size)

    @property
    def shape(self) -> tuple[int, ...]:
        """The 4-D grid's shape (:data:`AXIS_NAMES` order)."""
        if self.axes is None:
            raise ValueError("these points are not a grid (no axes)")
        return tuple(len(self.axes[k]) for k in AXIS_NAMES)

    @property
    def fuel_error_pct(self) -> np.ndarray:
        """Fuel error in % of the flight time from the radar fix to t7."""
        return 100.0 * self.fuel_error_s / float(self.meta.get("flight_time_s", np.nan))

    def consistent(self, threshold_km: float = 25.0) -> np.ndarray:
        """Boolean mask of the points with epsilon <= ``threshold_km`` (NaN is not consistent)."""
        with np.errstate(invalid="ignore"):
            return np.isfinite(self.epsilon_km) & (self.epsilon_km <= threshold_km)

    def params(self, i: int) -> dict[str, float]:
        """The parameters of point ``i`` (internal names: ttt_min, tk_deg, speed, fl)."""
        return {k: float(getattr(self, k)[i]) for k in AXIS_NAMES}

    def __repr__(self) -> str:
        n_ok = int(np.count_nonzero(self.consistent()))
        best = int(np.nanargmin(self.epsilon_km)) if len(self) and np.any(np.isfinite(self.epsilon_km)) else None
        s = f"GridResult({len(self)} points, {n_ok} with epsilon <= 25 km, {self.wall_time_s:.1f} s"
        if best is not None:
            p = self.params(best)
            s += (
                f"; best {self.epsilon_km[best]:.2f} km at TTT {p['ttt_min']:g} TK {p['tk_deg']:g} "
                f"{self.speed_key} {p['speed']:g} FL {p['fl']:g}"
            )
        return s + ")"

    # ------------------------------------------------------------------------------- families
    def families(self, threshold_km: float = 25.0) -> list[dict[str, Any]]:
        """Connected groups of consistent grid points, best first.

        Two points are neighbours when they differ by at most one grid step in every axis (full
        connectivity of the 4-D grid, diagonals included).  Each family is a dict: ``size``,
        ``best_epsilon_km``, ``best_index`` (flat index of its best point), ``best`` (that point's
        parameters), ``ranges`` (axis name -> (min, max) over the family), ``left_grid`` (members flagged)."""
        from scipy import ndimage

        mask = self.consistent(threshold_km).reshape(self.shape)
        labels, n_lab = ndimage.label(mask, structure=np.ones((3,) * mask.ndim, dtype=bool))
        flat = labels.ravel()
        order = np.argsort(flat, kind="stable")
        bounds = np.searchsorted(flat[order], np.arange(1, n_lab + 2))
        out = []
        for lab in range(n_lab):
            idx = order[bounds[lab] : bounds[lab + 1]]
            best = int(idx[np.argmin(self.epsilon_km[idx])])
            out.append(
                {
                    "size": int(idx.size),
                    "best_epsilon_km": float(self.epsilon_km[best]),
                    "best_index": best,
                    "best": self.params(best),
                    "ranges": {
                        k: (float(getattr(self, k)[idx].min()), float(getattr(self, k)[idx].max())) for k in AXIS_NAMES
                    },
                    "left_grid": int(np.count_nonzero(self.left_grid[idx])),
                }
            )
        return sorted(out, key=lambda fam: fam["best_epsilon_km"])

    # ------------------------------------------------------------------------------ solutions
    def solutions(self, problem: Problem, weather, threshold_km: float = 25.0, limit: int | None = None) -> list:
        """Full :class:`~mh370nlp.solution.Solution` objects of the consistent points, best first.

        One :class:`~mh370nlp.nlp.solver.Solver` for all (built once); each point is the NLP's own forward
        simulation (:meth:`Solver.evaluate`) with status ``"grid-evaluation"`` (handshakes, exact fuel error, end
        point E, epsilon without winds).  ``limit`` keeps the best ``limit`` points."""
        from ..nlp.solver import Solver

        weather = open_problem_weather(problem, weather)
        idx = np.flatnonzero(self.consistent(threshold_km))
        idx = idx[np.argsort(self.epsilon_km[idx], kind="stable")]
        if limit is not None:
            idx = idx[: max(int(limit), 0)]
        out: list = []
        if idx.size == 0:
            return out
        # one NLP for every point: a forward evaluation flies the point's own FL (a fixed FL is only a bound)
        first = float(self.fl[idx[0]])
        solver = Solver(problem, weather, fl_fixed=None if problem.bounds["fl"].free else first)
        names = tuple(o.name for o in solver.setup.bto_observations)
        if names != tuple(self.arc_names):
            raise Mh370Error(f"the problem fits {names}, the grid was evaluated at {tuple(self.arc_names)}")
        for i in idx:
            params = np.array([getattr(self, k)[i] for k in AXIS_NAMES], dtype=float)
            out.append(solver.evaluate(params, status="grid-evaluation"))
        return out

    # ---------------------------------------------------------------------------------- files
    def to_npz(self, path: str | Path) -> Path:
        """Write the result (compressed NumPy archive; no pickles)."""
        import io

        from ..results.io import atomic_write_bytes

        arrays = {k: np.asarray(getattr(self, k)) for k in _ARRAYS}
        if self.axes is not None:
            arrays.update({f"axis_{k}": np.asarray(v, dtype=float) for k, v in self.axes.items()})
        meta = {
            **self.meta,
            "wall_time_s": self.wall_time_s,
            "speed_key": self.speed_key,
            "grid": self.axes is not None,
        }
        buf = io.BytesIO()
        np.savez_compressed(
            buf, arc_names=np.array(self.arc_names, dtype=str), meta=np.array(json.dumps(meta)), **arrays
        )
        return atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def from_npz(cls, path: str | Path) -> GridResult:
        """Read a result written by :meth:`to_npz`."""
        with np.load(Path(path), allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[k] for k in _ARRAYS}
            axes = {k: z[f"axis_{k}"] for k in AXIS_NAMES} if meta.pop("grid") else None
            arc_names = tuple(str(s) for s in z["arc_names"])
        wall = float(meta.pop("wall_time_s"))
        speed_key = str(meta.pop("speed_key"))
        return cls(**arrays, arc_names=arc_names, wall_time_s=wall, axes=axes, speed_key=speed_key, meta=meta)


# ---------------------------------------------------------------------------------------- searches
def box_axes(problem: Problem, box: str = "refined") -> dict[str, np.ndarray]:
    """The axes (:data:`AXIS_NAMES` order) of the search box ``box`` of a problem file; without an FL axis
    the box is at the problem's FL."""
    if box not in problem.search:
        have = ", ".join(sorted(problem.search)) or "none"
        raise Mh370Error(f"{problem.path}: no [search.{box}] box (boxes: {have})")
    axes_in = problem.search[box]
    names = {"ttt_min": "ttt_min", "tk_deg": "tk_deg", "speed": problem.speed_key, "fl": "fl"}
    out = {}
    for k in AXIS_NAMES:
        if names[k] in axes_in:
            out[k] = np.asarray(axes_in[names[k]].values(), dtype=float)
        elif k == "fl":
            out[k] = np.array([float(problem.fl)])
        else:
            raise Mh370Error(f"{problem.path}: [search.{box}] has no axis {names[k]}")
    return out


def grid_search(
    problem: Problem,
    weather: WeatherGrid | str | Path | None = None,
    *,
    box: str = "refined",
    chunk_size: int = 8192,
    progress: Callable[[int, int], Any] | None = None,
    weather_eval: str = "fast",
    workers: int = 1,
) -> GridResult:
    """The forward model at every point of the problem file's search box ``box`` (``[search.<box>]``).

    Trajectories are integrated together, one chunk of at most ``chunk_size`` points of one FL at a time.
    ``progress(n_done, n_total)`` is called at the start and after each chunk.  ``workers > 1`` runs the chunks
    in that many spawned processes (each builds its own evaluator: ~3 s and ~400 MB per worker; a script that
    uses them needs the ``if __name__ == "__main__":`` guard of :mod:`multiprocessing`).
    ``weather_eval``: ``"fast"`` or ``"uvt"`` (see the module docs)."""
    axes = box_axes(problem, box)
    mesh = np.meshgrid(*(axes[k] for k in AXIS_NAMES), indexing="ij")
    points = {k: m.ravel() for k, m in zip(AXIS_NAMES, mesh, strict=True)}
    res = evaluate_points(
        problem, weather, points, chunk_size=chunk_size, progress=progress, weather_eval=weather_eval, workers=workers
    )
    res.axes = axes
    res.meta["box"] = box
    return res


def evaluate_points(
    problem: Problem,
    weather: WeatherGrid | str | Path | None,
    points: dict[str, Any],
    *,
    chunk_size: int = 8192,
    progress: Callable[[int, int], Any] | None = None,
    weather_eval: str = "fast",
    workers: int = 1,
    evaluator: GridEvaluator | None = None,
) -> GridResult:
    """The forward model at arbitrary points ``{"ttt_min": [...], "tk_deg": [...], "speed": [...], "fl": [...]}``
    (a point set, not a grid: no ``axes``).  ``evaluator`` re-uses a built :class:`GridEvaluator`."""
    t_wall = time.perf_counter()
    weather = open_problem_weather(problem, weather) if evaluator is None else evaluator.weather
    ev = evaluator or GridEvaluator(problem, weather, weather_eval=weather_eval)
    cols = {k: np.atleast_1d(np.asarray(points[k], dtype=float)).ravel() for k in AXIS_NAMES}
    n = cols["ttt_min"].size
    if any(c.size != n for c in cols.values()):
        raise ValueError("points: all four parameter arrays must have the same length")
    chunk_size = max(int(chunk_size), 1)
    chunks = []
    for fl in np.unique(cols["fl"]):
        idx = np.flatnonzero(cols["fl"] == fl)
        chunks += [(float(fl), idx[a : a + chunk_size]) for a in range(0, idx.size, chunk_size)]
    n_arcs = len(ev.arc_names)
    out = {
        k: np.empty((n, n_arcs)) if k in ("d_km", "lat_deg", "lon_deg", "gs_kt") else np.empty(n) for k in _PER_POINT
    }
    out["left_grid"] = np.zeros(n, dtype=bool)
    stats = {"weather_s": 0.0, "integration_s": 0.0}
    done = 0
    if progress is not None:
        progress(0, n)

    def collect(idx, r):
        nonlocal done
        for k in _PER_POINT:
            out[k][idx] = r[k]
        stats["weather_s"] += r["weather_s"]
        stats["integration_s"] += r["seconds"]
        done += idx.size
        if progress is not None:
            progress(done, n)

    tasks = [(fl, cols["ttt_min"][i], cols["tk_deg"][i], cols["speed"][i]) for fl, i in chunks]
    workers = max(1, min(int(workers), len(chunks)))
    if workers > 1:
        # spawned workers (CasADi objects are never shared across a fork), each building its own evaluator
        init = (problem, _weather_fields(weather), ev.weather_eval)
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker, initargs=init) as pool:
            futures = {pool.submit(_evaluate_chunk, *task): idx for task, (_, idx) in zip(tasks, chunks, strict=True)}
            for fut in as_completed(futures):
                collect(futures[fut], fut.result())
    else:
        for task, (_, idx) in zip(tasks, chunks, strict=True):
            collect(idx, ev.evaluate(task[1], task[2], task[3], task[0]))
    wall = time.perf_counter() - t_wall
    meta = {
        "problem": problem.name,
        "problem_sha256": problem.sha256,
        "weather_file": Path(str(weather.path)).name,
        "weather_sha256": getattr(weather, "sha256", "") or "",
        "weather_eval": ev.weather_eval if weather.method == "linear" else "uvt",
        "flight_time_s": ev.flight_time_s,
        "rk4_steps": ev.rk4_steps,
        "workers": workers,
        "chunks": len(chunks),
        "setup_s": ev.setup_s if evaluator is None else 0.0,
        "integration_s": stats["integration_s"],  # summed over chunks (CPU time of the workers)
        "weather_s": stats["weather_s"],
        "arithmetic_s": stats["integration_s"] - stats["weather_s"],
    }
    return GridResult(
        **{k: cols[k] for k in AXIS_NAMES},
        **out,
        arc_names=ev.arc_names,
        wall_time_s=wall,
        speed_key=problem.speed_key,
        meta=meta,
    )


_WORKER_EVALUATOR: GridEvaluator | None = None


def _weather_fields(w: WeatherGrid) -> dict[str, Any]:
    """The defining fields of a weather grid (plain arrays: cheap to pickle, no interpolant caches)."""
    names = (
        "path",
        "sha256",
        "times_s",
        "pressures_hpa",
        "lats_deg",
        "lons_deg",
        "u_ms",
        "v_ms",
        "t_k",
        "method",
        "out_of_domain",
        "notes",
        "winds_off",
    )
    return {k: getattr(w, k) for k in names}


def _init_worker(problem: Problem, weather_fields: dict[str, Any], weather_eval: str) -> None:
    global _WORKER_EVALUATOR
    _WORKER_EVALUATOR = GridEvaluator(problem, WeatherGrid(**weather_fields), weather_eval=weather_eval)


def _evaluate_chunk(fl, ttt, tk, speed):
    return _WORKER_EVALUATOR.evaluate(ttt, tk, speed, fl)
