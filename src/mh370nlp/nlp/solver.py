"""Fitting a problem: build the NLP once, solve from starts, turn the numbers into a :class:`Solution`.

``Solver(problem, weather)`` builds the symbolic graph and the IPOPT instance once; ``solver.solve(start)``
re-solves from a new start without rebuilding.  ``mh370nlp.solve(problem, start=...)`` is the one-call form
(it caches solvers per problem, weather and options).
"""

from __future__ import annotations

import hashlib
import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from .. import __version__
from ..core.constants import FT_M, KT_M_S, T7_S
from ..core.errors import Mh370Error, SolveError, WeatherDomainError
from ..core.timebase import format_utc
from ..inputs.handshakes import load_handshakes
from ..inputs.problem import PARAMS, Problem, check_against_weather, resolve_weather_path
from ..models import aircraft, bfo, bto
from ..models.atmosphere import fl_to_m
from ..models.dynamics import FlightModel
from ..results.solution import HandshakeFit, Solution
from ..weather import WeatherGrid, open_weather
from .transcription import Observation, TrajectoryNLP, TranscriptionOptions


def flight_model(problem: Problem) -> FlightModel:
    return FlightModel(
        t_radar_s=problem.t0_s,
        track0_deg=problem.track0_deg,
        bank_deg=problem.bank_deg,
        speed_mode=problem.speed_mode,
        turn_tau_s=problem.roll_in_s,
        turn_delta_deg=problem.roll_out_deg,
    )


def parse_start(text: str | dict | None, problem: Problem) -> dict[str, float]:
    """A start like ``ttt=10,tk=189,fl=400,mach=0.87`` (short or full names) merged over the defaults."""
    start = problem.default_start()
    if text is None:
        return start
    items = text.items() if isinstance(text, dict) else (kv.split("=", 1) for kv in text.split(",") if kv.strip())
    aliases = {
        "ttt": "ttt_min", "ttt_min": "ttt_min", "tk": "tk_deg", "tk_deg": "tk_deg", "fl": "fl",
        problem.speed_key: "speed", "speed": "speed", ("mach" if problem.speed_mode == "mach" else "tas"): "speed",
    }  # fmt: skip
    for kv in items:
        if isinstance(kv, list | tuple) and len(kv) == 2:
            k, v = kv
        else:
            raise Mh370Error(f"--start: expected name=value pairs, got {kv!r}")
        k = str(k).strip().lower()
        if k not in aliases:
            raise Mh370Error(f"--start: unknown parameter {k!r} (use ttt, tk, {problem.speed_key}, fl)")
        try:
            start[aliases[k]] = float(v)
        except ValueError:
            raise Mh370Error(f"--start: {k}={v!r} is not a number") from None
    for k in PARAMS:
        b = problem.bounds[k]
        if b.free and not b.lower <= start[k] <= b.upper:
            raise Mh370Error(
                f"--start: {problem.param_key(k)}={start[k]:g} outside its bounds [{b.lower:g}, {b.upper:g}]"
            )
    return start


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class Solver:
    """The NLP of one problem in one weather field, built once; ``solve(start)`` many times."""

    def __init__(self, problem: Problem, weather: WeatherGrid | str | None = None, *, fl_fixed: float | None = None):
        if weather is None or isinstance(weather, str | Path):
            wpath = resolve_weather_path(problem, None if weather is None else str(weather))
            weather = open_weather(wpath, method=problem.weather_method, out_of_domain=problem.weather_out_of_domain)
        check_against_weather(problem, weather)
        self.problem = problem
        self.weather = weather
        table = load_handshakes(problem.handshakes_path)
        self.table = table
        self.fitted = table.select(problem.select)
        bto_names = {hs.name for hs in self.fitted if hs.bto_us is not None and hs.use_bto}
        if not bto_names:
            raise Mh370Error(f"{problem.path}: observations.select: {problem.select!r} selects no usable BTO")
        bfo_names: set[str] = set()
        if problem.objective == "bto+bfo":
            bfo_names = {hs.name for hs in table.select(problem.bfo_select) if hs.use_bfo and hs.bfo_hz is not None}
            if not bfo_names:
                raise Mh370Error(f"{problem.path}: observations.bfo_select: {problem.bfo_select!r} selects no BFO")
        obs = []
        for hs in table:
            if hs.name in bto_names or hs.name in bfo_names:
                obs.append(Observation(hs.name, hs.time_s, hs.bto_us, hs.sigma_bto_us, hs.bfo_hz, hs.sigma_bfo_hz,
                                       use_bto=hs.name in bto_names, use_bfo=hs.name in bfo_names))  # fmt: skip
        self.obs = obs
        self.bto_names, self.bfo_names = bto_names, bfo_names
        # the BFO RMS of every solution is taken over the same BFOs (observations.bfo_select), fitted or not
        self.bfo_rms_names = {
            hs.name for hs in table.select(problem.bfo_select) if hs.use_bfo and hs.bfo_hz is not None
        }
        bounds = {k: (b.lower, b.upper) for k, b in problem.bounds.items()}
        fl = problem.fl if fl_fixed is None else fl_fixed
        if not problem.bounds["fl"].free:
            bounds["fl"] = (fl, fl)
        self.bounds = bounds
        s = problem.solver
        self.options = TranscriptionOptions(
            max_step_s=float(s["max_step_s"]),
            steps_per_interval=int(s["steps_per_interval"]),
            hessian=s["hessian"],
            max_iter=int(s["max_iter"]),
            tol=float(s["tol"]),
        )
        self.model = flight_model(problem)
        self.nlp = TrajectoryNLP(
            self.model,
            weather,
            obs,
            t7_s=T7_S,
            objective=problem.objective,
            fuel_mode=problem.fuel_constraint,
            fuel_weight_per_t2=problem.fuel_soft_weight_per_t2,
            glide_duration_s=problem.glide_duration_s,
            bounds=bounds,
            options=self.options,
            lat0_deg=problem.lat0_deg,
            lon0_deg=problem.lon0_deg,
            eph=problem.ephemeris,
            bto_bias_us=problem.bto_bias_us,
            bfo_bias_prior_hz=problem.bfo_bias_hz,
            bfo_bias_sigma_hz=problem.bfo_bias_sigma_hz,
        )
        self._weather_sha = getattr(weather, "sha256", "") or ""

    @property
    def build_time_s(self) -> float:
        return self.nlp.build_time_s

    # ------------------------------------------------------------------------------------ solve
    def solve(self, start: dict | str | None = None, *, raise_on_failure: bool = False) -> Solution:
        """Fit from ``start``.  A failed solve returns a Solution with ``success=False`` (or raises)."""
        st = parse_start(start, self.problem)
        if not self.problem.bounds["fl"].free:
            # FL is a decision variable held by equal bounds: another fixed FL is just other bounds, the same
            # graph and the same IPOPT instance (no rebuild)
            b = self.problem.bounds["fl"]
            if b.lower < b.upper and not b.lower <= st["fl"] <= b.upper:
                raise Mh370Error(f"start fl={st['fl']:g} outside parameters.fl [{b.lower:g}, {b.upper:g}]")
            self.nlp.bounds = {**self.nlp.bounds, "fl": (st["fl"], st["fl"])}
        res = self.nlp.solve(st)
        sol = self._solution(res)
        if raise_on_failure and not sol.success:
            raise SolveError(f"IPOPT {res.status} after {res.iterations} iterations")
        return sol

    # ------------------------------------------------------------------------------- prediction
    @staticmethod
    def _from_nodes(fn, nodes, states, arg, nsub: int, t_s: float) -> np.ndarray:
        """The state at ``t_s``, integrated by ``fn`` (F or G) from the node before it."""
        k = int(np.clip(np.searchsorted(nodes, t_s, side="right") - 1, 0, len(nodes) - 1))
        x = states[:, k]
        dt = t_s - nodes[k]
        if dt <= 1e-9:
            return x.copy()
        return np.array(fn(x, arg, nodes[k], dt / nsub)).ravel()

    def _state_at(self, res, p, t_s: float) -> np.ndarray:
        """Powered-flight state at any time in [t0, t7] (integrated from the node before it)."""
        return self._from_nodes(self.nlp.F, res.nodes_t_s, res.nodes_x, p, self.options.steps_per_interval, t_s)

    def _extend(self, x, p, t_from: float, t_to: float) -> np.ndarray:
        """Integrate the powered flight beyond t7 (to find when the fuel runs out)."""
        nsub, h_max = self.options.steps_per_interval, self.options.max_step_s
        t = t_from
        while t < t_to - 1e-9:
            dt = min(nsub * h_max, t_to - t)
            x = np.array(self.nlp.F(x, p, t, dt / nsub)).ravel()
            t += dt
        return x

    def _glide_at(self, res, q, t_s: float) -> np.ndarray:
        """Glide state at any time after t7."""
        return self._from_nodes(self.nlp.G, res.glide_t_s, res.glide_x, q, self.options.glide_steps, t_s)

    def _fuel_exhaustion_s(self, res, p) -> float:
        """Time (s after epoch) at which the modelled fuel reaches zero."""
        f7 = res.nodes_x[3, -1]
        if abs(f7) < 1e-9:
            return T7_S
        if f7 < 0:
            fuel = res.nodes_x[3]
            k = int(np.argmax(fuel <= 0.0))
            a, b = res.nodes_t_s[max(k - 1, 0)], res.nodes_t_s[k]
            return brentq(lambda t: self._state_at(res, p, t)[3], a, b, xtol=0.01)
        # fuel left at t7: fly on (winds clamped to the grid) until it runs out
        x7 = res.nodes_x[:, -1]
        burn_t_s = -float(self.nlp.F(x7, p, T7_S, 1.0)[3] - x7[3])  # t per 20 s of flight
        guess = f7 / max(burn_t_s / self.options.steps_per_interval, 1e-9)
        t_hi = T7_S + 1.5 * guess + 600.0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return brentq(lambda t: self._extend(x7, p, T7_S, t)[3], T7_S, t_hi, xtol=0.01)

    def _solution(self, res) -> Solution:
        prob, nlp, w = self.problem, self.nlp, self.weather
        p = res.params
        fl = float(p[3])
        h_m = fl_to_m(fl)
        warn_list: list[str] = []
        # the solved path against the weather grid's domain (the graph clamps; the policy decides here)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                w.check_domain(res.nodes_t_s, np.full_like(res.nodes_t_s, _p_hpa(fl)), res.nodes_x[0], res.nodes_x[1])
            warn_list += [str(c.message) for c in caught]
        except WeatherDomainError as exc:
            res = replace(res, success=False, status=f"{res.status}; trajectory leaves the weather grid ({exc})")
        q_model = self.model
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fd7 = q_model.flight_data(T7_S, list(res.nodes_x[:, -1]), list(p), w.with_policy("clamp"))
        mass7 = aircraft.ZERO_FUEL_MASS_KG + 1000.0 * max(float(res.nodes_x[3, -1]), 0.0)
        q = np.array([float(fd7["heading_deg"]), 0.0, mass7, T7_S])

        handshakes: list[HandshakeFit] = []
        fitted_names = self.bto_names | self.bfo_names
        bias_hz = float(res.bfo_bias_hz)
        bto_res2, bfo_res2 = [], []
        t_glide_end = T7_S + prob.glide_duration_s
        sum_d2 = 0.0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            wc = w.with_policy("clamp")
            for hs in self.table:
                if hs.time_s < prob.t0_s or hs.time_s > t_glide_end:
                    continue
                if hs.time_s <= T7_S + 1e-6:
                    x = self._state_at(res, p, hs.time_s)
                    fd = q_model.flight_data(hs.time_s, list(x), list(p), wc)
                    lat, lon, alt = float(x[0]), float(x[1]), h_m
                    ve, vn, vu = float(fd["ve_m_s"]), float(fd["vn_m_s"]), 0.0
                    gs, tas, hdg, trk = float(fd["gs_m_s"]), float(fd["tas_m_s"]), float(fd["heading_deg"]), float(x[2])
                    mach, fuel_kg, phase = float(fd["mach"]), 1000.0 * float(x[3]), "cruise"
                else:
                    g = self._glide_at(res, q, hs.time_s)
                    lat, lon, alt = float(g[0]), float(g[1]), float(g[2])
                    dg = q_model.glide_rates(hs.time_s, list(g), list(q), wc)
                    ve, vn, vu, trk, gs, tas, hdg, mach, fuel_kg, phase = _glide_kinematics(g, dg, q, wc, hs.time_s)
                pos = bto.geodesy.geodetic_to_ecef(lat, lon, alt)
                bto_pred = float(bto.bto_us(hs.time_s, pos, eph=prob.ephemeris, bias_us=prob.bto_bias_us))
                d_km = None
                if hs.bto_us is not None:
                    d_km = (
                        float(
                            bto.arc_distance_m(
                                hs.time_s, hs.bto_us, lat, lon, alt, eph=prob.ephemeris, bias_us=prob.bto_bias_us
                            )  # fmt: skip
                        )
                        / 1000.0
                    )
                used = hs.name in fitted_names
                if hs.name in self.bto_names and d_km is not None:
                    sum_d2 += d_km * d_km
                bfo_pred = float(bfo.bfo_hz(hs.time_s, lat, lon, alt, ve, vn, vu, bias_hz=bias_hz,
                                            eph=prob.ephemeris))  # fmt: skip
                if hs.name in self.bto_names:
                    bto_res2.append((bto_pred - hs.bto_us) ** 2)
                if hs.name in self.bfo_rms_names:
                    bfo_res2.append((bfo_pred - hs.bfo_hz) ** 2)
                handshakes.append(
                    HandshakeFit(
                        name=hs.name,
                        time_utc=hs.time_utc,
                        arc=hs.arc,
                        used_in_fit=used,
                        lat_deg=lat,
                        lon_deg=lon,
                        alt_ft=alt / FT_M,
                        gs_kt=gs / KT_M_S,
                        tas_kt=tas / KT_M_S,
                        mach=mach,
                        heading_deg=float(np.mod(hdg, 360.0)),
                        track_deg=float(np.mod(trk, 360.0)),
                        vertical_speed_ft_min=vu / FT_M * 60.0,
                        fuel_kg=fuel_kg,
                        bto_obs_us=hs.bto_us,
                        bto_pred_us=bto_pred,
                        bto_residual_us=None if hs.bto_us is None else bto_pred - hs.bto_us,
                        arc_distance_km=d_km,
                        bfo_obs_hz=hs.bfo_hz,
                        bfo_pred_hz=bfo_pred,
                        bfo_residual_hz=None if hs.bfo_hz is None else bfo_pred - hs.bfo_hz,
                        phase=phase,
                    )
                )
            eps = math.sqrt(sum_d2)
            # epsilon with the winds switched off (same parameters, temperature kept)
            xc = nlp.simulate(p, calm=True)
            d_calm = [
                float(
                    bto.arc_distance_m(
                        o.time_s, o.bto_us, xc[0, k], xc[1, k], h_m, eph=prob.ephemeris, bias_us=prob.bto_bias_us
                    )
                )
                / 1000.0  # fmt: skip
                for o, k in zip(nlp.obs, nlp.obs_node, strict=True)
                if o.use_bto and o.bto_us is not None
            ]
            eps_calm = math.sqrt(sum(d * d for d in d_calm))
            t_ex = self._fuel_exhaustion_s(res, p) if res.success else float("nan")
            flight_time = T7_S - prob.t0_s
            err_s = t_ex - T7_S
            locus = []
            for rate in prob.glide_locus_turn_rates_deg_s:
                gl = nlp.glide_from(res.nodes_x[:, -1], p, turn_rate_deg_s=rate)
                locus.append({"turn_rate_deg_s": rate, "lat_deg": float(gl[0, -1]), "lon_deg": float(gl[1, -1]),
                              "alt_ft": float(gl[2, -1]) / FT_M})  # fmt: skip
        fuel0 = float(res.nodes_x[3, 0]) * 1000.0
        tk = float(p[1])
        params = {
            "ttt_min": float(p[0]),
            "tk_deg": float(np.mod(tk, 360.0)),
            "tk_unwrapped_deg": tk,
            "turn_direction": "left" if tk < prob.track0_deg else "right",
            "turn_angle_deg": abs(prob.track0_deg - tk),
            prob.speed_key: float(p[2]),
            "fl": fl,
            "fl_free": bool(prob.bounds["fl"].free),
            "bank_deg": prob.bank_deg,
            "track0_deg": prob.track0_deg,
            "turn_start_utc": format_utc(prob.t0_s + 60.0 * float(p[0])),
            "bfo_bias_hz": bias_hz,
            "bfo_bias_estimated": bool(self.bfo_names),
        }
        gend = res.glide_x[:, -1]
        end_point = {
            "time_utc": format_utc(res.glide_t_s[-1]),
            "lat_deg": float(gend[0]),
            "lon_deg": float(gend[1]),
            "alt_ft": float(gend[2]) / FT_M,
            "glide_duration_s": prob.glide_duration_s,
            "glide_heading_deg": float(np.mod(q[0], 360.0)),
            "t7_lat_deg": float(res.nodes_x[0, -1]),
            "t7_lon_deg": float(res.nodes_x[1, -1]),
        }
        traj = (
            [
                {
                    "time_utc": format_utc(t),
                    "lat_deg": float(x[0]),
                    "lon_deg": float(x[1]),
                    "alt_ft": h_m / FT_M,
                    "track_deg": float(np.mod(x[2], 360.0)),
                    "fuel_kg": 1000.0 * float(x[3]),
                }  # fmt: skip
                for t, x in zip(res.nodes_t_s, res.nodes_x.T, strict=True)
            ]
            + [
                {
                    "time_utc": format_utc(t),
                    "lat_deg": float(g[0]),
                    "lon_deg": float(g[1]),
                    "alt_ft": float(g[2]) / FT_M,
                    "track_deg": float(np.mod(q[0], 360.0)),
                    "fuel_kg": 0.0,
                }  # fmt: skip
                for t, g in zip(res.glide_t_s[1:], res.glide_x.T[1:], strict=True)
            ]
        )
        err_pct = 100.0 * err_s / flight_time if math.isfinite(err_s) else float("nan")
        fuel = {
            "constraint": prob.fuel_constraint,
            "fuel_at_radar_kg": fuel0,
            "fuel_at_t7_kg": 1000.0 * float(res.nodes_x[3, -1]),
            "exhaustion_utc": format_utc(t_ex) if math.isfinite(t_ex) else None,
            "fuel_error_s": err_s if math.isfinite(err_s) else None,
            "fuel_error_pct": err_pct if math.isfinite(err_pct) else None,
            "fuel_confirmed": bool(math.isfinite(err_pct) and abs(err_pct) <= prob.fuel_confirmed_pct),
            "flight_time_s": flight_time,
            "zero_fuel_mass_kg": aircraft.ZERO_FUEL_MASS_KG,
        }
        solver = {
            "status": res.status,
            "success": res.success,
            "iterations": res.iterations,
            "solve_time_s": res.wall_time_s,
            "build_time_s": nlp.build_time_s,
            "objective_value": res.objective,
            "hessian": self.options.hessian,
            "shooting_intervals": nlp.n_int,
            "rk4_steps": nlp.n_int * self.options.steps_per_interval,
            "max_step_s": float(np.max(nlp._h)),
        }
        return Solution(
            problem={
                "name": prob.name,
                "path": prob.path,
                "sha256": prob.sha256,
                "select": prob.select,
                "ephemeris": prob.ephemeris,
                "bto_bias_us": prob.bto_bias_us,
                "bfo_bias_hz": prob.bfo_bias_hz,
            },  # fmt: skip
            weather={
                "file": Path(str(w.path)).name,
                "sha256": self._weather_sha,
                "method": w.method,
                "out_of_domain": w.out_of_domain,
            },  # fmt: skip
            start={prob.param_key(k): float(v) for k, v in res.start.items()},
            parameters=params,
            epsilon_km=eps,
            epsilon_no_wind_km=eps_calm,
            bto_rms_us=math.sqrt(sum(bto_res2) / len(bto_res2)) if bto_res2 else 0.0,
            bfo_rms_hz=math.sqrt(sum(bfo_res2) / len(bfo_res2)) if bfo_res2 else 0.0,
            objective=prob.objective,
            handshakes=handshakes,
            fuel=_finite(fuel),
            end_point=end_point,
            glide_locus=locus,
            trajectory=traj,
            solver=solver,
            success=res.success,
            warnings=warn_list,
            software={"mh370nlp": __version__},
        )


def _p_hpa(fl: float) -> float:
    from ..models.atmosphere import isa_pressure_hpa_from_fl

    return float(isa_pressure_hpa_from_fl(fl))


def _finite(d: dict) -> dict:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def _glide_kinematics(g, dg, q, weather, t_s):
    """Velocity and air data during the glide (for BFO predictions after t7)."""
    from ..models.geodesy import meridian_radius_m, prime_vertical_radius_m

    lat, lon, h = (float(v) for v in g)
    dlat, dlon, dh = (float(v) for v in dg)
    vn = dlat * np.pi / 180.0 * (float(meridian_radius_m(lat)) + h)
    ve = dlon * np.pi / 180.0 * (float(prime_vertical_radius_m(lat)) + h) * math.cos(math.radians(lat))
    heading = float(q[0] + q[1] * (t_s - q[3]))
    tas = float(aircraft.glide_tas_m_s(q[2], aircraft.glide_isa_density(max(h, 0.0))))
    from ..models.atmosphere import isa_temperature_k, speed_of_sound_m_s

    mach = tas / float(speed_of_sound_m_s(isa_temperature_k(max(h, 0.0))))
    gs = math.hypot(ve, vn)
    trk = math.degrees(math.atan2(ve, vn))
    return ve, vn, dh, trk, gs, tas, heading, mach, 0.0, "glide"


_CACHE: dict = {}


def solve(problem: Problem | str | Path, start=None, *, weather: WeatherGrid | str | None = None) -> Solution:
    """Fit ``problem`` from ``start`` (dict or ``"ttt=10,tk=189,fl=400,mach=0.87"``).  Solvers are cached,
    so repeated calls with the same problem and weather re-use the built NLP."""
    from ..inputs.problem import load_problem

    if not isinstance(problem, Problem):
        problem = load_problem(problem)
    st = parse_start(start, problem)
    fl_fixed = None if problem.bounds["fl"].free else st["fl"]
    key = (problem.sha256, problem.path, str(getattr(weather, "path", weather)), problem.bounds["fl"].free)
    solver = _CACHE.get(key)
    if solver is None:
        solver = Solver(problem, weather, fl_fixed=fl_fixed)
        _CACHE.clear()  # one problem at a time keeps memory bounded
        _CACHE[key] = solver
    return solver.solve(st)
