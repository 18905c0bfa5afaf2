"""Multiple-shooting transcription of the flight hypothesis, solved with IPOPT.

The NLP is built **once** per problem (and weather field); new starts only change numbers handed to the same
solver object, never the symbolic graph.

Time grid
    The events are the radar fix t0, every observation the objective uses, and t7.  Each stretch between two
    events is cut into shooting intervals of equal length, at most ``steps_per_interval * max_step_s`` long; an
    interval is integrated with ``steps_per_interval`` classical RK4 steps (so the step is at most
    ``max_step_s``, 10 s by default, as in the paper).  One CasADi function integrates an interval; it is
    ``map``-ped over all intervals.
Decision variables
    ``p = (ttt_min, tk_deg, speed, fl)`` (a parameter held fixed has equal bounds: FL by default), the state at
    every node, and the glide state at its nodes.
Constraints
    the start state (its fuel from the 17:07 -> 18:22 bookkeeping, which depends on FL and speed), continuity
    at every node, the glide's start at the 7th arc, and fuel exhaustion at t7 (hard by default).
Objective
    ``"arc-distance"``: sum of squared arc distances d_i (km^2), so epsilon = sqrt(objective);
    ``"bto"``: sum of squared BTO residuals over sigma_BTO.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..core.errors import SolveError
from ..models import aircraft, bfo, bto
from ..models.atmosphere import fl_to_m
from ..models.dynamics import FlightModel

IPOPT_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True)
class Observation:
    """One observation the objective uses."""

    name: str
    time_s: float
    bto_us: float | None
    sigma_bto_us: float | None
    bfo_hz: float | None = None
    sigma_bfo_hz: float | None = None
    use_bto: bool = True
    use_bfo: bool = False


@dataclass(frozen=True)
class TranscriptionOptions:
    max_step_s: float = 10.0
    steps_per_interval: int = 20
    glide_steps: int = 27
    hessian: str = "limited-memory"  # "limited-memory" | "exact"
    max_iter: int = 300
    tol: float = 1e-8
    acceptable_tol: float = 1e-5
    print_level: int = 0
    linear_solver: str = "mumps"
    map_mode: str = "serial"  # "serial" | "thread"
    map_workers: int = 2
    function_options: dict = field(default_factory=dict)
    nlpsol_options: dict = field(default_factory=dict)
    jacobian: str = "blocks"  # "blocks" (per-interval Jacobians) | "ad" (CasADi's AD of the whole map)


@dataclass
class NlpResult:
    """What one IPOPT run returns (numbers only)."""

    success: bool
    status: str
    iterations: int
    wall_time_s: float
    objective: float
    params: np.ndarray
    nodes_t_s: np.ndarray
    nodes_x: np.ndarray  # (4, N+1)
    glide_t_s: np.ndarray
    glide_x: np.ndarray  # (3, Ng+1)
    start: dict = field(default_factory=dict)
    bfo_bias_hz: float = 150.0


def rk4(f, t0, x0, h, n: int):
    """``n`` classical Runge-Kutta steps of size ``h`` for dx/dt = f(t, x) (both backends)."""
    x, t = x0, t0
    for _ in range(n):
        k1 = f(t, x)
        k2 = f(t + 0.5 * h, [xi + 0.5 * h * ki for xi, ki in zip(x, k1, strict=True)])
        k3 = f(t + 0.5 * h, [xi + 0.5 * h * ki for xi, ki in zip(x, k2, strict=True)])
        k4 = f(t + h, [xi + h * ki for xi, ki in zip(x, k3, strict=True)])
        x = [xi + h / 6.0 * (a + 2 * b + 2 * c + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True)]
        t = t + h
    return x


def time_grid(events_s, max_interval_s: float) -> tuple[np.ndarray, list[int]]:
    """Node times covering the sorted event times, and the node index of each event."""
    ev = np.unique(np.asarray(events_s, dtype=float))
    nodes = [ev[0]]
    index = [0]
    for a, b in zip(ev[:-1], ev[1:], strict=True):
        k = max(1, math.ceil((b - a) / max_interval_s - 1e-9))
        nodes.extend(a + (b - a) * (np.arange(1, k + 1) / k))
        index.append(len(nodes) - 1)
    return np.array(nodes), index


class TrajectoryNLP:
    """The shooting NLP of one problem in one weather field, built once and solved from many starts."""

    def __init__(
        self,
        model: FlightModel,
        weather,
        observations: list[Observation],
        *,
        t7_s: float,
        objective: str = "arc-distance",
        fuel_mode: str = "hard",
        fuel_weight_per_t2: float = 1.0,
        glide_duration_s: float = 540.0,
        bounds: dict[str, tuple[float, float]],
        options: TranscriptionOptions | None = None,
        lat0_deg: float,
        lon0_deg: float,
        eph="table4",
        bto_bias_us: float = bto.BTO_BIAS_US,
        bfo_bias_prior_hz: float = 150.0,
        bfo_bias_sigma_hz: float = 25.0,
    ):
        t_build = time.perf_counter()
        self.model = model
        self.lat0, self.lon0 = float(lat0_deg), float(lon0_deg)
        self.weather = weather
        self.obs = [o for o in observations if o.time_s > model.t_radar_s]
        self.t7_s = float(t7_s)
        self.objective_kind = objective
        self.fuel_mode = fuel_mode
        self.fuel_weight = fuel_weight_per_t2
        self.glide_duration_s = glide_duration_s
        self.opt = options or TranscriptionOptions()
        self.eph = eph
        self.bto_bias_us = bto_bias_us
        self.bfo_bias_prior_hz = bfo_bias_prior_hz
        self.bfo_bias_sigma_hz = bfo_bias_sigma_hz
        self.bounds = bounds
        if not self.obs:
            raise SolveError("no observation after the start time: nothing to fit")

        nsub = self.opt.steps_per_interval
        events = [model.t_radar_s, *(o.time_s for o in self.obs), self.t7_s]
        self.t_nodes, ev_index = time_grid(events, nsub * self.opt.max_step_s)
        ev_times = np.unique(np.asarray(events, dtype=float))
        self.obs_node = [ev_index[int(np.searchsorted(ev_times, o.time_s))] for o in self.obs]
        self.n_int = len(self.t_nodes) - 1
        self.t7_node = len(self.t_nodes) - 1
        dts = np.diff(self.t_nodes)
        self._h = dts / nsub
        ng_int = max(1, math.ceil(glide_duration_s / (self.opt.glide_steps * self.opt.max_step_s) - 1e-9))
        self.t_glide = self.t7_s + np.linspace(0.0, glide_duration_s, ng_int + 1)
        self._hg = np.diff(self.t_glide) / self.opt.glide_steps

        self.F = self._interval_function(weather, nsub)
        self.G = self._glide_function(weather, self.opt.glide_steps)
        self._F_calm = None
        self.sim = self.F.mapaccum("simulate", self.n_int)
        self._build_nlp()
        self.build_time_s = time.perf_counter() - t_build

    # ----------------------------------------------------------------------------- functions
    def _interval_function(self, weather, nsub: int, name: str = "interval") -> ca.Function:
        """x_{k+1} = F(x_k, p, t0, h): ``nsub`` RK4 steps of the powered flight."""
        return self._rk4_function(name, self.model.rates, 4, weather, nsub, ("x", "p", "xf"), self.opt.function_options)

    def _glide_function(self, weather, nsub: int) -> ca.Function:
        """g_{k+1} = G(g_k, q, t0, h): ``nsub`` RK4 steps of the glide."""
        return self._rk4_function("glide", self.model.glide_rates, 3, weather, nsub, ("g", "q", "gf"), {})

    @staticmethod
    def _rk4_function(name, rates, nx: int, weather, nsub: int, names, options) -> ca.Function:
        """An SX function (state, parameters, t0, h) -> state after ``nsub`` RK4 steps of ``rates``."""
        x, q = ca.SX.sym(names[0], nx), ca.SX.sym(names[1], 4)
        t0, h = ca.SX.sym("t0"), ca.SX.sym("h")
        ql = [q[i] for i in range(4)]
        xn = rk4(lambda t, xs: rates(t, xs, ql, weather), t0, [x[i] for i in range(nx)], h, nsub)
        return ca.Function(name, [x, q, t0, h], [ca.vertcat(*xn)], [names[0], names[1], "t0", "h"], [names[2]], options)

    def calm_interval_function(self) -> ca.Function:
        """The interval integrator with the wind switched off (temperature kept); built on first use."""
        if self._F_calm is None:
            calm = self.weather.without_wind()
            self._F_calm = self._interval_function(calm, self.opt.steps_per_interval, "interval_calm")
        return self._F_calm

    def _start_state_numeric(self, p):
        saved = self.weather
        try:
            self.weather = saved.with_policy("clamp")
            return self.start_state(p)
        finally:
            self.weather = saved

    def start_state(self, p):
        """Initial state (both backends) at the radar fix: fuel from the 17:07 bookkeeping."""
        m = self.model
        ttt, tk, speed, fl = p
        _, _, _, tas, _ = m.air(m.t_radar_s, self.lat0, self.lon0, speed, fl, self.weather)
        fuel = aircraft.fuel_bookkeeping(fl, tas, t_radar_s=m.t_radar_s).fuel_1822_kg
        return [self.lat0 + 0.0 * ttt, self.lon0 + 0.0 * ttt, m.track0_deg + 0.0 * ttt, fuel / 1000.0]

    # ----------------------------------------------------------------------------------- NLP
    def _build_nlp(self):
        n, ng = self.n_int, len(self.t_glide) - 1
        nx = 4 * (n + 1)
        # w = (p[4], node states, glide states, BFO bias); the bias is fixed unless the BFO is fitted
        self._nw = 4 + nx + 3 * (ng + 1) + 1
        w = ca.MX.sym("w", self._nw)
        p = w[0:4]
        X = ca.reshape(w[4 : 4 + nx], 4, n + 1)
        XG = ca.reshape(w[4 + nx : self._nw - 1], 3, ng + 1)
        self._bias = w[self._nw - 1]
        pl = [p[i] for i in range(4)]
        x0 = self.start_state(pl)

        Fm = self.F.map(n, self.opt.map_mode, self.opt.map_workers) if self.opt.map_mode != "serial" else self.F.map(n)
        Xn = Fm(X[:, :-1], ca.repmat(p, 1, n), ca.DM(self.t_nodes[:-1]).T, ca.DM(self._h).T)
        g = [X[:, 0] - ca.vertcat(*x0), ca.vec(X[:, 1:] - Xn)]
        # glide from the 7th arc at constant heading (the heading held at t7)
        x7 = [X[i, self.t7_node] for i in range(4)]
        fd = self.model.flight_data(self.t7_s, x7, pl, self.weather)
        mass7 = aircraft.ZERO_FUEL_MASS_KG + 1000.0 * ca.fmax(x7[3], 0.0)
        q = ca.vertcat(fd["heading_deg"], 0.0, mass7, self.t7_s)
        Gm = self.G.map(ng)
        XGn = Gm(XG[:, :-1], ca.repmat(q, 1, ng), ca.DM(self.t_glide[:-1]).T, ca.DM(self._hg).T)
        g += [XG[:, 0] - ca.vertcat(x7[0], x7[1], fl_to_m(pl[3])), ca.vec(XG[:, 1:] - XGn)]
        self._n_eq = sum(gi.numel() for gi in g)
        if self.fuel_mode == "hard":
            g.append(x7[3])
        residuals = self._residuals(X, pl)
        obj = ca.sumsqr(residuals)
        if self.fuel_mode == "soft":
            obj = obj + self.fuel_weight * x7[3] ** 2
        self._residual_fn = ca.Function("residuals", [w], [residuals])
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
            # Generalised Gauss-Newton: the Lagrangian's Hessian is replaced by lam_f * 2 J^T J of the residuals
            # (plus the soft fuel term); the constraints' curvature is left out, as in Bock's shooting methods.
            opts["ipopt.hessian_approximation"] = "exact"
            lam_f = ca.MX.sym("lam_f")
            lam_g = ca.MX.sym("lam_g", G.numel())
            r = residuals
            if self.fuel_mode == "soft":
                r = ca.vertcat(r, math.sqrt(self.fuel_weight) * x7[3])
            jr = ca.jacobian(r, w)
            hess = ca.triu(2.0 * lam_f * ca.mtimes(jr.T, jr))
            opts["hess_lag"] = ca.Function(
                "nlp_hess_l",
                [w, ca.MX.sym("p", 0), lam_f, lam_g],
                [hess],
                ["x", "p", "lam_f", "lam_g"],
                ["triu_hess_gamma_x_x"],
            )
        if self.opt.jacobian == "blocks":
            opts["jac_g"] = self._block_jacobian(w, g, Xn_index=1)
        self.solver = ca.nlpsol("mh370", "ipopt", {"x": w, "f": obj, "g": G}, opts)
        self._ng = G.numel()

    def _block_jacobian(self, w, g, Xn_index: int) -> ca.Function:
        """The constraint Jacobian assembled from per-interval blocks.

        Each shooting interval's Jacobian d x_{k+1} / d(x_k, p) comes from one SX function that returns the
        end state and its 4 x 8 Jacobian together (mapped over the intervals), so the weather interpolant's
        derivatives are evaluated once per RK4 stage instead of once per AD direction of the whole map.
        The continuity rows are linear in (x_k, x_{k+1}, p) given those blocks; CasADi's AD handles the rest
        (start state, glide, fuel), which is small."""
        n = self.n_int
        nx = 4 * (n + 1)
        p = w[0:4]
        X = ca.reshape(w[4 : 4 + nx], 4, n + 1)
        xs, ps, t0, h = ca.SX.sym("x", 4), ca.SX.sym("p", 4), ca.SX.sym("t0"), ca.SX.sym("h")
        xf = self.F(xs, ps, t0, h)
        JF = ca.Function("interval_jac", [xs, ps, t0, h], [xf, ca.jacobian(xf, ca.vertcat(xs, ps))])
        XF, JJ = JF.map(n)(X[:, :-1], ca.repmat(p, 1, n), ca.DM(self.t_nodes[:-1]).T, ca.DM(self._h).T)
        # A surrogate linear in a dummy copy of w has exactly the blocks as its Jacobian.
        wd = ca.MX.sym("wd", self._nw)
        pd = wd[0:4]
        Xd = ca.reshape(wd[4 : 4 + nx], 4, n + 1)
        lin = []
        for k in range(n):
            blk = JJ[:, 8 * k : 8 * k + 8]
            lin.append(Xd[:, k + 1] - ca.mtimes(blk[:, 0:4], Xd[:, k]) - ca.mtimes(blk[:, 4:8], pd))
        j_cont = ca.jacobian(ca.vertcat(*lin), wd)
        g_cont = ca.vec(X[:, 1:] - XF)
        others = [gi for i, gi in enumerate(g) if i != Xn_index]
        jac_rows = [ca.jacobian(others[0], w), j_cont] + [ca.jacobian(gi, w) for gi in others[1:]]
        g_all = ca.vertcat(others[0], g_cont, *others[1:])
        return ca.Function(
            "nlp_jac_g", [w, ca.MX.sym("p", 0)], [g_all, ca.vertcat(*jac_rows)], ["x", "p"], ["g", "jac_g_x"]
        )

    @property
    def fits_bfo(self) -> bool:
        return self.objective_kind == "bto+bfo"

    def _residuals(self, X, pl):
        h = fl_to_m(pl[3])
        res = []
        for o, k in zip(self.obs, self.obs_node, strict=True):
            lat, lon = X[0, k], X[1, k]
            if self.objective_kind == "bto+bfo":
                if o.use_bto and o.bto_us is not None:
                    pred = bto.bto_us_geodetic(o.time_s, lat, lon, h, eph=self.eph, bias_us=self.bto_bias_us)
                    res.append((pred - o.bto_us) / o.sigma_bto_us)
                if o.use_bfo and o.bfo_hz is not None:
                    fd = self.model.flight_data(o.time_s, [X[i, k] for i in range(4)], pl, self.weather)
                    pred = bfo.bfo_hz(o.time_s, lat, lon, h, fd["ve_m_s"], fd["vn_m_s"], 0.0, bias_hz=self._bias,
                                      eph=self.eph)  # fmt: skip
                    res.append((pred - o.bfo_hz) / o.sigma_bfo_hz)
                continue
            if not o.use_bto or o.bto_us is None:
                continue
            if self.objective_kind == "arc-distance":
                d = bto.arc_distance_m(o.time_s, o.bto_us, lat, lon, h, eph=self.eph, bias_us=self.bto_bias_us)
                res.append(d / 1000.0)
            elif self.objective_kind == "bto":
                pred = bto.bto_us_geodetic(o.time_s, lat, lon, h, eph=self.eph, bias_us=self.bto_bias_us)
                res.append((pred - o.bto_us) / o.sigma_bto_us)
            else:
                raise ValueError(f"unknown objective {self.objective_kind!r}")
        if self.fits_bfo:  # the bias's prior (DSTG: 25 Hz around 150 Hz)
            res.append((self._bias - self.bfo_bias_prior_hz) / self.bfo_bias_sigma_hz)
        return ca.vertcat(*res)

    # --------------------------------------------------------------------------------- solving
    def simulate(self, params, calm: bool = False) -> np.ndarray:
        """Node states (4, N+1) of a forward simulation with ``params`` (no optimisation)."""
        p = np.asarray(params, dtype=float)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            x0 = np.array([float(v) for v in self._start_state_numeric(list(p))])
        if calm:
            if getattr(self, "_sim_calm", None) is None:
                self._sim_calm = self.calm_interval_function().mapaccum("simulate_calm", self.n_int)
            sim = self._sim_calm
        else:
            sim = self.sim
        xs = np.array(sim(x0, np.tile(p[:, None], (1, self.n_int)), self.t_nodes[:-1][None, :], self._h[None, :]))
        return np.hstack([x0[:, None], xs])

    def glide_from(self, x7, params, turn_rate_deg_s: float = 0.0, calm: bool = False) -> np.ndarray:
        """Glide node states (3, Ng+1) from the t7 state, at a constant turn rate."""
        weather = self.weather.without_wind() if calm else self.weather
        # the graph clamps to the grid; so does this numeric twin (the caller checks the domain afterwards)
        weather = weather.with_policy("clamp")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fd = self.model.flight_data(self.t7_s, list(x7), list(params), weather)
        mass = aircraft.ZERO_FUEL_MASS_KG + 1000.0 * max(float(x7[3]), 0.0)
        g = np.array([x7[0], x7[1], fl_to_m(params[3])], dtype=float)
        q = np.array([float(fd["heading_deg"]), turn_rate_deg_s, mass, self.t7_s])
        out = [g]
        for t0, h in zip(self.t_glide[:-1], self._hg, strict=True):
            g = np.array(self.G(g, q, t0, h)).ravel()
            out.append(g)
        return np.array(out).T

    def solve(self, start: dict) -> NlpResult:
        """Solve from ``start`` (keys ttt_min, tk_deg, speed, fl).  Parameters with equal bounds stay fixed."""
        names = ("ttt_min", "tk_deg", "speed", "fl")
        p0 = np.array([float(start[k]) for k in names])
        lb = np.full(self._nw, -np.inf)
        ub = np.full(self._nw, np.inf)
        for i, k in enumerate(names):
            lo, hi = self.bounds[k]
            lb[i], ub[i] = lo, hi
            p0[i] = min(max(p0[i], lo), hi)
        b0 = self.bfo_bias_prior_hz
        if self.fits_bfo:
            lb[-1], ub[-1] = b0 - 10 * self.bfo_bias_sigma_hz, b0 + 10 * self.bfo_bias_sigma_hz
        else:
            lb[-1] = ub[-1] = b0
        X0 = self.simulate(p0)
        G0 = self.glide_from(X0[:, -1], p0)
        w0 = np.concatenate([p0, X0.T.ravel(), G0.T.ravel(), [b0]])
        lbg = np.zeros(self._ng)
        ubg = np.zeros(self._ng)
        t = time.perf_counter()
        sol = self.solver(x0=w0, lbx=lb, ubx=ub, lbg=lbg, ubg=ubg)
        wall = time.perf_counter() - t
        st = self.solver.stats()
        status = str(st.get("return_status", "unknown"))
        wopt = np.array(sol["x"]).ravel()
        n = self.n_int
        X = wopt[4 : 4 + 4 * (n + 1)].reshape(n + 1, 4).T
        XG = wopt[4 + 4 * (n + 1) : -1].reshape(-1, 3).T
        return NlpResult(
            success=bool(st.get("success", False)) and status in IPOPT_SUCCESS,
            status=status,
            iterations=int(st.get("iter_count", -1)),
            wall_time_s=wall,
            objective=float(sol["f"]),
            params=wopt[:4],
            nodes_t_s=self.t_nodes.copy(),
            nodes_x=X,
            glide_t_s=self.t_glide.copy(),
            glide_x=XG,
            start=dict(start),
            bfo_bias_hz=float(wopt[-1]),
        )
