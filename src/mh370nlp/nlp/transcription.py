"""Multiple-shooting transcription of the flight hypothesis, solved with IPOPT.

The NLP is built **once** per problem (and weather field); new starts only change numbers handed to the same
solver object, never the symbolic graph.  How the hypothesis is stated (the rates of
:class:`~mh370nlp.models.dynamics.FlightModel`, the residuals of :class:`~mh370nlp.nlp.objective.Residuals`) is
apart from how it is transcribed here (rockit's split).

Time grid
    :class:`~mh370nlp.nlp.timegrid.TimeGrid`: nodes at the radar fix, every fitted observation and t7, intervals
    of ``steps_per_interval`` RK4 steps of at most ``max_step_s``.  One CasADi function integrates an interval;
    it is ``map``-ped over all intervals.
Decision variables
    ``w = (p, X, b)``: the parameters ``p = (ttt_min, tk_deg, speed, fl)`` (a parameter held fixed has equal
    bounds: FL by default), the state at every node ``X`` (4 x (N+1)), and the BFO bias ``b`` (fixed unless the
    BFO is fitted).
Constraints
    the start state (its fuel from the 17:07 -> 18:22 bookkeeping, which depends on FL and speed), continuity at
    every node, and fuel exhaustion at t7 (hard by default).
Objective
    the sum of squared residuals (``"arc-distance"``: km^2, so epsilon = sqrt(objective)), plus the soft fuel
    term when the fuel constraint is soft.

The glide after t7 fits no observation, so it is not part of the NLP: :meth:`TrajectoryNLP.glide` integrates it
from the solved t7 state with the same RK4 function builder.

Public seams for other layers (the grid search, the reports): :attr:`TrajectoryNLP.time_grid`, :meth:`simulate`,
:meth:`glide`, :meth:`start_state_numeric`, :attr:`residual_function` and :meth:`residuals_at`.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from ..core.constants import BFO_BIAS_HZ
from ..core.errors import SolveError
from ..inputs.model import Solver as SolverDefaults
from ..models.atmosphere import fl_to_m
from ..models.dynamics import FlightModel
from ..models.integrate import rk4
from .objective import Residuals
from .timegrid import TimeGrid

IPOPT_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
PARAM_NAMES = ("ttt_min", "tk_deg", "speed", "fl")
NX = 4  # powered-flight state: lat_deg, lon_deg, track_deg, fuel_t
NP = 4  # parameters
NG = 4  # glide state: lat_deg, lon_deg, h_m, dist_m
NQ = 5  # glide parameters: heading0_deg, turn_rate_deg_s, mass_kg, t_start_s, sink_m_s


@dataclass(frozen=True)
class TranscriptionOptions:
    # the options a problem file sets default to its [solver] defaults (declared once, in inputs.model)
    max_step_s: float = SolverDefaults.model_fields["max_step_s"].default
    steps_per_interval: int = SolverDefaults.model_fields["steps_per_interval"].default
    glide_interval_s: float = 60.0  # the glide's reported nodes; RK4 steps of at most max_step_s between them
    glide_max_s: float = 4 * 3600.0  # a best-glide descent that has not reached the sea by then is an error
    hessian: str = SolverDefaults.model_fields["hessian"].default  # "gauss-newton" | "limited-memory" | "exact"
    max_iter: int = SolverDefaults.model_fields["max_iter"].default
    tol: float = SolverDefaults.model_fields["tol"].default
    acceptable_tol: float = 1e-5
    print_level: int = 0
    linear_solver: str = "mumps"
    map_mode: str = "serial"  # "serial" | "thread"
    map_workers: int = 2
    function_options: dict = field(default_factory=dict)
    nlpsol_options: dict = field(default_factory=dict)
    jacobian: str = "blocks"  # "blocks" (per-interval Jacobians) | "ad" (CasADi's AD of the whole map)


@dataclass(frozen=True)
class Glide:
    """A glide in numbers: its parameters ``q`` (see FlightModel.glide_rates), node times and states (4, n)."""

    q: np.ndarray
    t_s: np.ndarray
    x: np.ndarray

    @property
    def end(self) -> np.ndarray:
        return self.x[:, -1]

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])


@dataclass
class NlpResult:
    """What one IPOPT run (or one forward evaluation) returns: numbers only."""

    success: bool
    status: str
    iterations: int
    wall_time_s: float
    objective: float
    params: np.ndarray
    nodes_x: np.ndarray  # (4, N+1) on the NLP's time grid
    start: dict = field(default_factory=dict)
    bfo_bias_hz: float = BFO_BIAS_HZ


class TrajectoryNLP:
    """The shooting NLP of one problem in one weather field, built once and solved from many starts."""

    def __init__(
        self,
        model: FlightModel,
        weather,
        residuals: Residuals,
        grid: TimeGrid,
        *,
        fuel_mode: str = "hard",
        fuel_weight_per_t2: float = 1.0,
        bounds: dict[str, tuple[float, float]],
        options: TranscriptionOptions | None = None,
    ):
        t_build = time.perf_counter()
        self.model = model
        self.weather = weather
        self.residuals = residuals
        self.time_grid = grid
        self.fuel_mode = fuel_mode
        self.fuel_weight = fuel_weight_per_t2
        self.opt = options or TranscriptionOptions()
        self.bounds = dict(bounds)
        if not residuals.observations:
            raise SolveError("no observation after the start time: nothing to fit")
        self.F = self.interval_function(self.weather)
        self.G = self.glide_function(self.weather)
        self._calm: dict[str, ca.Function] = {}
        self._sim = self.F.mapaccum("simulate", grid.n_intervals)
        n = grid.n_intervals
        ps, Xs, bs = ca.MX.sym("p", NP), ca.MX.sym("X", NX, n + 1), ca.MX.sym("bfo_bias_hz")
        r = self._residual_expr([ps[i] for i in range(NP)], Xs, bs)
        self.residual_function = ca.Function("residuals", [ps, Xs, bs], [r], ["p", "X", "bfo_bias_hz"], ["r"])
        self.solver = None  # the IPOPT instance, built on the first solve (a forward evaluation needs none)
        self.build_time_s = time.perf_counter() - t_build

    def build(self) -> None:
        """Build the NLP and its IPOPT instance (once; :meth:`solve` calls it)."""
        if self.solver is None:
            t = time.perf_counter()
            self._build_nlp()
            self.build_time_s += time.perf_counter() - t

    # ----------------------------------------------------------------------------- functions
    def interval_function(self, weather, name: str = "interval") -> ca.Function:
        """x_{k+1} = F(x_k, p, t0, h): ``steps_per_interval`` RK4 steps of the powered flight."""
        return _rk4_function(name, self.model.rates, NX, NP, weather, self.opt.steps_per_interval, ("x", "p", "xf"),
                             self.opt.function_options)  # fmt: skip

    @property
    def glide_substeps(self) -> int:
        """RK4 steps per glide interval (so that no step is longer than ``max_step_s``)."""
        return max(1, math.ceil(self.opt.glide_interval_s / self.opt.max_step_s - 1e-9))

    def glide_function(self, weather, name: str = "glide") -> ca.Function:
        """g_{k+1} = G(g_k, q, t0, h): ``glide_substeps`` RK4 steps of the glide."""
        return _rk4_function(name, self.model.glide_rates, NG, NQ, weather, self.glide_substeps, ("g", "q", "gf"), {})

    def _calm_functions(self) -> dict[str, ca.Function]:
        """The interval and glide integrators with the wind switched off (temperature kept), built on first use."""
        if not self._calm:
            calm = self.weather.without_wind()
            F = self.interval_function(calm, "interval_calm")
            self._calm = {"F": F, "sim": F.mapaccum("simulate_calm", self.time_grid.n_intervals),
                          "G": self.glide_function(calm, "glide_calm")}  # fmt: skip
        return self._calm

    def start_state_numeric(self, params) -> np.ndarray:
        """The start state of ``params`` in numbers (weather clamped to the grid, as the graph does)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            x0 = self.model.start_state(list(params), self.weather.with_policy("clamp"))
        return np.array([np.asarray(v, dtype=float) for v in x0], dtype=float)

    # ----------------------------------------------------------------------------------- NLP
    def _build_nlp(self):
        grid, n = self.time_grid, self.time_grid.n_intervals
        nx = NX * (n + 1)
        self._nw = NP + nx + 1  # w = (p, node states, BFO bias)
        w = ca.MX.sym("w", self._nw)
        p, X, bias = w[0:NP], ca.reshape(w[NP : NP + nx], NX, n + 1), w[self._nw - 1]
        pl = [p[i] for i in range(NP)]
        x0 = self.model.start_state(pl, self.weather)

        Fm = self.F.map(n, self.opt.map_mode, self.opt.map_workers) if self.opt.map_mode != "serial" else self.F.map(n)
        t0s, hs = ca.DM(grid.nodes_s[:-1]).T, ca.DM(grid.step_s).T
        Xn = Fm(X[:, :-1], ca.repmat(p, 1, n), t0s, hs)
        g = [X[:, 0] - ca.vertcat(*x0), ca.vec(X[:, 1:] - Xn)]
        fuel7 = X[3, n]
        if self.fuel_mode == "hard":
            g.append(fuel7)
        r = self._residual_expr(pl, X, bias)
        obj = ca.sumsqr(r)
        if self.fuel_mode == "soft":
            obj = obj + self.fuel_weight * fuel7**2
        G = ca.vertcat(*g)
        opts = {
            "ipopt.print_level": self.opt.print_level,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.max_iter": self.opt.max_iter,
            "ipopt.tol": self.opt.tol,
            "ipopt.acceptable_tol": self.opt.acceptable_tol,
            "ipopt.hessian_approximation": self.opt.hessian,
            "ipopt.linear_solver": self.opt.linear_solver,
            **self.opt.nlpsol_options,
        }
        if self.opt.hessian == "gauss-newton":
            opts["ipopt.hessian_approximation"] = "exact"
            rr = ca.vertcat(r, math.sqrt(self.fuel_weight) * fuel7) if self.fuel_mode == "soft" else r
            opts["hess_lag"] = _gauss_newton_hessian(w, rr, G.numel())
        if self.opt.jacobian == "blocks":
            opts["jac_g"] = self._block_jacobian(w, g)
        self.solver = ca.nlpsol("mh370", "ipopt", {"x": w, "f": obj, "g": G}, opts)
        self._ng = G.numel()

    def _residual_expr(self, pl, X, bias):
        states = [[X[i, k] for i in range(NX)] for k in self.time_grid.obs_node]
        return ca.vertcat(*self.residuals(states, pl, self.weather, bias))

    def _block_jacobian(self, w, g) -> ca.Function:
        """The constraint Jacobian assembled from per-interval blocks.

        Each shooting interval's Jacobian d x_{k+1} / d(x_k, p) comes from one SX function that returns the
        end state and its 4 x 8 Jacobian together (mapped over the intervals), so the weather interpolant's
        derivatives are evaluated once per RK4 stage instead of once per AD direction of the whole map.
        The continuity rows are linear in (x_k, x_{k+1}, p) given those blocks; CasADi's AD handles the rest
        (start state, fuel), which is small."""
        grid, n = self.time_grid, self.time_grid.n_intervals
        nx = NX * (n + 1)
        p, X = w[0:NP], ca.reshape(w[NP : NP + nx], NX, n + 1)
        xs, ps, t0, h = ca.SX.sym("x", NX), ca.SX.sym("p", NP), ca.SX.sym("t0"), ca.SX.sym("h")
        xf = self.F(xs, ps, t0, h)
        JF = ca.Function("interval_jac", [xs, ps, t0, h], [xf, ca.jacobian(xf, ca.vertcat(xs, ps))])
        XF, JJ = JF.map(n)(X[:, :-1], ca.repmat(p, 1, n), ca.DM(grid.nodes_s[:-1]).T, ca.DM(grid.step_s).T)
        # A surrogate linear in a dummy copy of w has exactly the blocks as its Jacobian.
        wd = ca.MX.sym("wd", self._nw)
        pd, Xd = wd[0:NP], ca.reshape(wd[NP : NP + nx], NX, n + 1)
        lin = []
        for k in range(n):
            blk = JJ[:, 2 * NX * k : 2 * NX * (k + 1)]
            lin.append(Xd[:, k + 1] - ca.mtimes(blk[:, 0:NX], Xd[:, k]) - ca.mtimes(blk[:, NX : 2 * NX], pd))
        j_cont = ca.jacobian(ca.vertcat(*lin), wd)
        others = [g[0], *g[2:]]  # start state, then the fuel constraint when hard
        jac_rows = [ca.jacobian(others[0], w), j_cont] + [ca.jacobian(gi, w) for gi in others[1:]]
        g_all = ca.vertcat(others[0], ca.vec(X[:, 1:] - XF), *others[1:])
        return ca.Function(
            "nlp_jac_g", [w, ca.MX.sym("p", 0)], [g_all, ca.vertcat(*jac_rows)], ["x", "p"], ["g", "jac_g_x"]
        )

    @property
    def fits_bfo(self) -> bool:
        return self.residuals.fits_bfo

    @property
    def bfo_bias_prior_hz(self) -> float:
        return self.residuals.bfo_bias_prior_hz

    # ----------------------------------------------------------------------------- evaluation
    def simulate(self, params, calm: bool = False) -> np.ndarray:
        """Node states (4, N+1) of a forward simulation of ``params`` (no optimisation)."""
        p = np.asarray(params, dtype=float)
        grid = self.time_grid
        x0 = self.start_state_numeric(p)
        sim = self._calm_functions()["sim"] if calm else self._sim
        xs = np.array(sim(x0, np.tile(p[:, None], (1, grid.n_intervals)), grid.nodes_s[:-1][None, :],
                          grid.step_s[None, :]))  # fmt: skip
        return np.hstack([x0[:, None], xs])

    def residuals_at(self, params, X, bfo_bias_hz: float | None = None) -> np.ndarray:
        """The residual vector (numbers) of node states ``X`` and ``params``."""
        bias = self.bfo_bias_prior_hz if bfo_bias_hz is None else bfo_bias_hz
        return np.asarray(self.residual_function(np.asarray(params, float), X, bias)).ravel()

    def objective_at(self, params, X, bfo_bias_hz: float | None = None) -> float:
        """The NLP's objective at a point (the soft fuel term included)."""
        r = self.residuals_at(params, X, bfo_bias_hz)
        obj = float(r @ r)
        if self.fuel_mode == "soft":
            obj += self.fuel_weight * float(X[3, -1]) ** 2
        return obj

    def glide(self, x7, params, turn_rate_deg_s: float = 0.0, calm: bool = False) -> Glide:
        """The glide from the t7 state to the sea, at a constant turn rate (the model's descent)."""
        model, t7 = self.model, self.time_grid.t7_s
        weather = (self.weather.without_wind() if calm else self.weather).with_policy("clamp")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fd = model.flight_data(t7, list(x7), list(params), weather)
        h7 = float(fl_to_m(params[3]))
        duration = model.glide_duration_s
        sink = h7 / duration if duration > 0 else 0.0
        q = np.array([float(fd["heading_deg"]), turn_rate_deg_s, model.aircraft.mass_kg(max(float(x7[3]), 0.0)), t7,
                      sink])  # fmt: skip
        G = self._calm_functions()["G"] if calm else self.G
        nsub, step = self.glide_substeps, self.opt.glide_interval_s

        def advance(g, t, dt):
            return np.array(G(g, q, t, dt / nsub)).ravel()

        g, t = np.array([x7[0], x7[1], h7, 0.0], dtype=float), t7
        times, states = [t], [g]
        if model.glide_descent == "paper":  # the sink rate brings it to the sea at t7 + duration exactly
            n = max(1, math.ceil(duration / step - 1e-9)) if duration > 0 else 0
            for _ in range(n):
                dt = min(step, t7 + duration - t)
                g, t = advance(g, t, dt), t + dt
                times.append(t), states.append(g)
            states[-1] = states[-1].copy()
            states[-1][2] = 0.0  # the rounding of the last step: the descent ends at the surface
            return Glide(q, np.array(times), np.array(states).T)
        while g[2] > 0.0:
            if t - t7 > self.opt.glide_max_s:
                raise SolveError(f"the best-glide descent from FL{float(params[3]):g} has not reached the sea "
                                 f"{self.opt.glide_max_s / 3600:g} h after t7")  # fmt: skip
            g_next = advance(g, t, step)
            if g_next[2] > 0.0:
                g, t = g_next, t + step
            else:  # the last, partial interval: where the descent reaches h = 0
                dt = brentq(lambda d, g0=g, t0=t: advance(g0, t0, d)[2], 0.0, step, xtol=1e-3)
                g, t = advance(g, t, dt), t + dt
                g[2] = 0.0
            times.append(t), states.append(g)
        return Glide(q, np.array(times), np.array(states).T)

    # --------------------------------------------------------------------------------- solving
    def solve(self, start: dict) -> NlpResult:
        """Solve from ``start`` (keys ttt_min, tk_deg, speed, fl).  Parameters with equal bounds stay fixed."""
        self.build()
        p0 = np.array([float(start[k]) for k in PARAM_NAMES])
        lb, ub = np.full(self._nw, -np.inf), np.full(self._nw, np.inf)
        for i, k in enumerate(PARAM_NAMES):
            lo, hi = self.bounds[k]
            lb[i], ub[i] = lo, hi
            p0[i] = min(max(p0[i], lo), hi)
        b0, sb = self.bfo_bias_prior_hz, self.residuals.bfo_bias_sigma_hz
        lb[-1], ub[-1] = (b0 - 10 * sb, b0 + 10 * sb) if self.fits_bfo else (b0, b0)
        X0 = self.simulate(p0)
        w0 = np.concatenate([p0, X0.T.ravel(), [b0]])
        t = time.perf_counter()
        sol = self.solver(x0=w0, lbx=lb, ubx=ub, lbg=np.zeros(self._ng), ubg=np.zeros(self._ng))
        wall = time.perf_counter() - t
        st = self.solver.stats()
        status = str(st.get("return_status", "unknown"))
        wopt = np.array(sol["x"]).ravel()
        return NlpResult(
            success=bool(st.get("success", False)) and status in IPOPT_SUCCESS,
            status=status,
            iterations=int(st.get("iter_count", -1)),
            wall_time_s=wall,
            objective=float(sol["f"]),
            params=wopt[:NP],
            nodes_x=wopt[NP:-1].reshape(-1, NX).T,
            start=dict(start),
            bfo_bias_hz=float(wopt[-1]),
        )

    def evaluate(self, params, status: str = "evaluated") -> NlpResult:
        """The forward model at ``params`` as an :class:`NlpResult` (no optimisation; the BFO bias at its prior)."""
        p = np.asarray(params, dtype=float)
        t = time.perf_counter()
        X = self.simulate(p)
        return NlpResult(
            success=True,
            status=status,
            iterations=0,
            wall_time_s=time.perf_counter() - t,
            objective=self.objective_at(p, X),
            params=p,
            nodes_x=X,
            start=dict(zip(PARAM_NAMES, (float(v) for v in p), strict=True)),
            bfo_bias_hz=self.bfo_bias_prior_hz,
        )


def _rk4_function(name, rates, nx: int, nq: int, weather, nsub: int, names, options) -> ca.Function:
    """An SX function (state, parameters, t0, h) -> state after ``nsub`` RK4 steps of ``rates``."""
    x, q = ca.SX.sym(names[0], nx), ca.SX.sym(names[1], nq)
    t0, h = ca.SX.sym("t0"), ca.SX.sym("h")
    ql = [q[i] for i in range(nq)]
    xn = rk4(lambda t, xs: rates(t, xs, ql, weather), t0, [x[i] for i in range(nx)], h, nsub)
    return ca.Function(name, [x, q, t0, h], [ca.vertcat(*xn)], [names[0], names[1], "t0", "h"], [names[2]], options)


def _gauss_newton_hessian(w, residuals, n_constraints: int) -> ca.Function:
    """Generalised Gauss-Newton: the Lagrangian's Hessian replaced by lam_f * 2 J^T J of the residuals; the
    constraints' curvature is left out, as in Bock's shooting methods."""
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", n_constraints)
    jr = ca.jacobian(residuals, w)
    hess = ca.triu(2.0 * lam_f * ca.mtimes(jr.T, jr))
    return ca.Function("nlp_hess_l", [w, ca.MX.sym("p", 0), lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"],
                       ["triu_hess_gamma_x_x"])  # fmt: skip
