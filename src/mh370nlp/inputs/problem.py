"""Problem files: a flight hypothesis stated in TOML, read into an immutable :class:`Problem`.

The keys, their types, ranges and defaults are declared once, in the pydantic models of
:mod:`mh370nlp.inputs.model` (the JSON Schema ``schemas/problem.schema.json`` is generated from them).  Units are
part of the key names (``bank_deg``, ``duration_min``, ``lat_deg``); a key with another unit suffix is reported
as a wrong unit.  Every fault is one line naming the key and the file: an unknown key, a wrong type or unit, a
value out of range, inverted bounds, a step that does not divide its axis, or a time outside the ephemeris or the
weather.  The file is UTF-8 text; a leading byte-order mark (as some Windows editors write) is accepted.  A file
may extend another and give only what differs (``extends``; the merge: :mod:`mh370nlp.inputs.extends`).  See
``docs/cli.md`` for the key reference and ``problems/pleter2016.toml`` for an annotated example.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ..core.constants import T7_S
from ..core.errors import Mh370Error, ProblemFileError
from ..core.timebase import format_clock, parse_utc
from ..models.aircraft import Aircraft, FuelBookkeeping
from ..models.satellite import ephemeris
from .extends import PATH_KEYS, Chain, read_chain, read_document
from .files import file_fault
from .model import EXHAUSTION_WINDOW_UTC, SPEED2_KEYS, SPEED_KEYS, ProblemFile, fault_parts, first_fault

PARAMS = ("ttt_min", "tk_deg", "speed", "fl")


@dataclass(frozen=True)
class Bound:
    lower: float
    upper: float
    free: bool = True
    start: float | None = None


@dataclass(frozen=True)
class Axis:
    """One axis of a start grid: lower..upper (inclusive) in steps of ``step``."""

    lower: float
    upper: float
    step: float

    def values(self):
        """The axis values; never beyond ``upper`` (a file's step divides the range: the model checks it)."""
        import numpy as np

        n = math.floor((self.upper - self.lower) / self.step + 1e-9) + 1
        return np.round(self.lower + self.step * np.arange(n), 10)


@dataclass(frozen=True)
class SweepSettings:
    """The start grid of ``mh370nlp sweep`` and how optima are grouped.

    ``starts`` maps a box name to its axes (internal names: ttt_min, tk_deg, speed, fl); ``boxes`` lists the
    boxes a default sweep runs.  Two optima are the same solution when every parameter agrees within
    ``cluster_tol``.  ``bounds`` overrides the NLP bounds of [parameters] for the sweep (e.g. TK over all
    tracks, unwrapped: 111..471 deg covers both turn directions).  Defaults: :class:`mh370nlp.inputs.model.Sweep`."""

    starts: dict[str, dict[str, Axis]]
    boxes: tuple[str, ...]
    cluster_tol: dict[str, float]
    bounds: dict[str, Bound]
    threshold_km: float
    timeout_s: float
    retries: int
    region: tuple[str, ...] = ()
    screen_steps: dict[str, float | None] = field(default_factory=dict)  # None: the default stride of the box
    screen_step_s: float = 300.0
    basin_km: float = 150.0
    density_bin_deg: float = 0.1
    density_tol_deg: float = 0.05
    screen: dict[str, dict[str, Axis]] = field(default_factory=dict)


@dataclass(frozen=True)
class Problem:
    """A flight hypothesis.  Times are s after 2014-03-07T00:00Z."""

    path: str
    sha256: str
    name: str
    description: str
    reference: str
    t0_s: float
    lat0_deg: float
    lon0_deg: float
    track0_deg: float
    bank_deg: float
    roll_in_s: float
    roll_out_deg: float
    speed_mode: str
    fl: float
    select: str
    bfo_select: str
    objective: str
    handshakes_path: str | None
    fuel_constraint: str
    fuel_soft_weight_per_t2: float
    fuel_confirmed_pct: float
    glide_duration_s: float
    glide_locus_turn_rates_deg_s: tuple[float, ...]
    glide_descent: str
    glide_polar: tuple[float, float] | None  # (C_D0, K2) of the best-glide descent; None: the aircraft's
    aircraft: Aircraft
    bookkeeping: FuelBookkeeping
    bounds: dict[str, Bound]
    search: dict[str, dict[str, Axis]]
    solver: dict[str, Any]
    weather_path: str | None
    weather_method: str
    weather_out_of_domain: str
    ephemeris: str
    bto_bias_us: float
    bfo_bias_hz: float
    bfo_bias_sigma_hz: float
    sweep: SweepSettings | None
    navigation: str = "constant-track"
    speed_change: bool = False
    waypoint: tuple[float, float] | None = None
    exhaustion: str = "t7"  # "t7", "free", or a UTC time
    exhaustion_window_s: tuple[float, float] = (T7_S, T7_S)

    @property
    def speed_key(self) -> str:
        """The name of the speed parameter in files and outputs: ``mach``, ``tas_kt`` or ``cas_kt``."""
        return SPEED_KEYS[self.speed_mode]

    @property
    def param_names(self) -> tuple[str, ...]:
        """Every decision variable (internal names): the four of :data:`PARAMS`, then the hypothesis's extras
        (the order of :attr:`mh370nlp.models.dynamics.FlightModel.param_names`)."""
        extra = ("speed2", "speed_change_min") if self.speed_change else ()
        return PARAMS + extra + (("wp_lat_deg", "wp_lon_deg") if self.waypoint is not None else ())

    def param_key(self, internal: str) -> str:
        """The file and output name of an internal parameter name."""
        if internal == "speed":
            return self.speed_key
        return SPEED2_KEYS[self.speed_mode] if internal == "speed2" else internal

    def default_start(self) -> dict[str, float]:
        """Start values: each parameter's ``start``, else the middle of its bounds (FL: ``cruise.fl``)."""
        out = {}
        for k in self.param_names:
            b = self.bounds[k]
            if b.start is not None:
                out[k] = b.start
            elif k == "fl":  # held fixed, or free: cruise.fl is the level the hypothesis names
                out[k] = self.fl
            else:
                out[k] = 0.5 * (b.lower + b.upper) if b.free else b.lower
        return out


# ------------------------------------------------------------------------------------ reading
def read_problem_text(path: str | Path) -> str:
    """The text of a problem file (not of its bases), with the checks of :func:`load_problem` on the file."""
    raw, _ = read_document(Path(path))
    return raw.decode("utf-8-sig")


_PATH_KEYS = {"": "extends", **dict(PATH_KEYS)}  # the keys that hold paths relative to the file, by section


def rebase_problem_paths(text: str, old_dir: str | Path, new_dir: str | Path) -> str:
    """The text of a problem file moved from ``old_dir`` to ``new_dir``: its relative paths (``extends``,
    ``weather.path``, ``observations.handshakes``) rewritten so that they still name the same files."""
    import re

    section = ""
    out = []
    for line in text.splitlines():
        m = re.match(r"^\s*\[([^\]]+)\]", line)
        if m:
            section = m.group(1).strip()
        key = _PATH_KEYS.get(section)
        m = re.match(rf'^(\s*{key}\s*=\s*")([^"]*)(".*)$', line) if key else None
        if m and m.group(2) and not os.path.isabs(m.group(2)):
            target = (Path(old_dir) / m.group(2)).resolve()
            line = f"{m.group(1)}{os.path.relpath(target, Path(new_dir).resolve())}{m.group(3)}"
        out.append(line)
    return "\n".join(out) + ("\n" if text.endswith("\n") else "")


def _file_model(chain: Chain) -> ProblemFile:
    try:
        return ProblemFile.model_validate(chain.document)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        key, fault = first_fault(errors)
        more = f"; {len(errors) - 1} more fault(s) after this one" if len(errors) > 1 else ""
        at = chain.blame(fault_parts(errors[0]))
        via = f"; a base of {chain.files[0]}" if at != chain.files[0] else ""
        raise ProblemFileError(at, key, fault + more + via) from None


def _bound(b) -> Bound:
    return Bound(b.lower, b.upper, b.free, b.start)


def _axes(box, speed_key: str, *, internal: bool) -> dict[str, Axis]:
    out = {}
    for k in ("ttt_min", "tk_deg", speed_key, "fl"):
        a = getattr(box, k)
        if a is not None:
            out["speed" if internal and k == speed_key else k] = Axis(a.lower, a.upper, a.step)
    return out


def _sweep_settings(f: ProblemFile, search: dict[str, dict[str, Axis]]) -> SweepSettings:
    key = f.speed_key
    sw = f.sweep
    starts = {box: _axes(axes, key, internal=True) for box, axes in sw.starts.items()}
    if not starts:  # no start grid given: start from every point of the search boxes
        starts = {box: {("speed" if k == key else k): a for k, a in axes.items()} for box, axes in search.items()}
    tol = sw.cluster_tol
    speed_tol = tol.mach if key == "mach" or getattr(tol, key) is None else getattr(tol, key)
    bounds = {
        ("speed" if k == key else k): _bound(getattr(sw.bounds, k))
        for k in ("ttt_min", "tk_deg", key, "fl")
        if getattr(sw.bounds, k) is not None
    }
    st = sw.screen_steps
    return SweepSettings(
        starts=starts,
        boxes=tuple(sw.boxes or starts),
        cluster_tol={"ttt_min": tol.ttt_min, "tk_deg": tol.tk_deg, "speed": speed_tol, "fl": tol.fl},
        bounds=bounds,
        threshold_km=sw.threshold_km,
        timeout_s=sw.timeout_s,
        retries=sw.retries,
        region=tuple(sw.region or search),
        screen_steps={"ttt_min": st.ttt_min, "tk_deg": st.tk_deg, "speed": getattr(st, key), "fl": st.fl},
        screen_step_s=sw.screen_step_s,
        basin_km=sw.basin_km,
        density_bin_deg=sw.density_bin_deg,
        density_tol_deg=sw.density_tol_deg,
        screen={box: _axes(axes, key, internal=True) for box, axes in sw.screen.items()},
    )


def load_problem(path: str | Path) -> Problem:
    """Read and check a problem file, and the bases it extends (:mod:`mh370nlp.inputs.extends`).  Raises
    :class:`ProblemFileError` naming the key, the fault and the file."""
    path = Path(path)
    chain = read_chain(path, ProblemFile)
    f = _file_model(chain)
    key = f.speed_key
    hs = f.observations.handshakes or None  # absolute: read_chain resolved it
    if hs is not None and (fault := file_fault(Path(hs))) is not None:
        raise ProblemFileError(path, "observations.handshakes", f"{hs}: {fault}")
    p = f.parameters
    search = {box: _axes(axes, key, internal=False) for box, axes in f.search.items()}
    return Problem(
        path=str(path),
        sha256=chain.sha256,
        name=f.name,
        description=f.description,
        reference=f.reference,
        t0_s=parse_utc(f.start.time_utc),
        lat0_deg=f.start.lat_deg,
        lon0_deg=f.start.lon_deg,
        track0_deg=f.start.track_deg,
        bank_deg=f.turn.bank_deg,
        roll_in_s=f.turn.roll_in_s,
        roll_out_deg=f.turn.roll_out_deg,
        speed_mode=f.cruise.speed,
        fl=f.cruise.fl,
        select=f.observations.select,
        bfo_select=f.observations.bfo_select,
        objective=f.observations.objective,
        handshakes_path=hs,
        fuel_constraint=f.fuel.constraint,
        fuel_soft_weight_per_t2=f.fuel.soft_weight_per_t2,
        fuel_confirmed_pct=f.fuel.confirmed_within_pct,
        glide_duration_s=60.0 * f.glide.duration_min,
        glide_locus_turn_rates_deg_s=tuple(f.glide.locus_turn_rates_deg_s),
        glide_descent=f.glide.descent,
        glide_polar=None if f.glide.cd0 is None else (f.glide.cd0, f.glide.k2),
        aircraft=Aircraft(**f.aircraft.model_dump()),
        bookkeeping=FuelBookkeeping(
            t_takeoff_s=parse_utc(f.fuel.takeoff_utc),
            fuel_at_takeoff_kg=f.fuel.fuel_at_takeoff_kg,
            t_acars_s=parse_utc(f.fuel.acars_utc),
            fuel_at_acars_kg=f.fuel.fuel_at_acars_kg,
            average_flow_kg_h=f.fuel.average_flow_kg_h,
            takeoff_climb_ft=f.fuel.takeoff_climb_ft,
            acars_fl=f.fuel.acars_fl,
            manoeuvre_fl=tuple(f.fuel.manoeuvre_fl),
        ),
        bounds={
            "ttt_min": _bound(p.ttt_min),
            "tk_deg": _bound(p.tk_deg),
            "speed": _bound(getattr(p, key)),
            "fl": _bound(p.fl) if p.fl is not None else Bound(f.cruise.fl, f.cruise.fl, False),
            **_extra_bounds(f),
        },
        search=search,
        solver=f.solver.model_dump(),
        weather_path=f.weather.path or None,
        weather_method=f.weather.method,
        weather_out_of_domain=f.weather.out_of_domain,
        ephemeris=ephemeris(f.satellite.ephemeris).name,
        bto_bias_us=f.satellite.bto_bias_us,
        bfo_bias_hz=f.satellite.bfo_bias_hz,
        bfo_bias_sigma_hz=f.satellite.bfo_bias_sigma_hz,
        sweep=_sweep_settings(f, search),
        navigation=f.cruise.navigation,
        speed_change=f.cruise.speed_change,
        waypoint=None if f.cruise.waypoint is None else (f.cruise.waypoint.lat_deg, f.cruise.waypoint.lon_deg),
        exhaustion=f.fuel.exhaustion,
        exhaustion_window_s=_exhaustion_window(f.fuel.exhaustion),
    )


def _exhaustion_window(exhaustion: str) -> tuple[float, float]:
    """The bounds of the fuel exhaustion time (equal when it is given)."""
    if exhaustion == "t7":
        return (T7_S, T7_S)
    if exhaustion == "free":
        lo, hi = (parse_utc(x) for x in EXHAUSTION_WINDOW_UTC)
        return (lo, hi)
    t = parse_utc(exhaustion)
    return (t, t)


def _extra_bounds(f: ProblemFile) -> dict[str, Bound]:
    """The bounds of the hypothesis's extra decision variables (a speed change, a free waypoint)."""
    out = {}
    p, c = f.parameters, f.cruise
    if c.speed_change:
        out["speed2"] = _bound(getattr(p, SPEED2_KEYS[c.speed]))
        out["speed_change_min"] = _bound(p.speed_change_min)
    if c.waypoint is not None:
        for k, v in (("wp_lat_deg", c.waypoint.lat_deg), ("wp_lon_deg", c.waypoint.lon_deg)):
            b = getattr(p, k)
            out[k] = Bound(v, v, False, v) if b is None else Bound(b.lower, b.upper, b.free, v)
    return out


# ------------------------------------------------------------------------------------ weather
def resolve_weather_path(problem: Problem, cli_value: str | None = None) -> str:
    """The weather file to use: ``--weather``, else ``$MH370NLP_WEATHER``, else the problem's [weather] path.

    A path that is missing, a directory or empty is a fault of where it came from (the option, the variable or
    ``weather.path``), reported on one line before the grid reader sees it."""
    for origin, value in (("--weather", cli_value), ("MH370NLP_WEATHER", os.environ.get("MH370NLP_WEATHER"))):
        if value:
            if (fault := file_fault(Path(value))) is not None:
                raise Mh370Error(f"{origin}: {value}: {fault}")
            return value
    if problem.weather_path:
        if (fault := file_fault(Path(problem.weather_path))) is not None:
            raise ProblemFileError(problem.path, "weather.path", f"{problem.weather_path}: {fault}")
        return problem.weather_path
    raise ProblemFileError(
        problem.path, "weather.path", "no weather given: use --weather PATH, set MH370NLP_WEATHER, or set weather.path"
    )


def check_against_weather(problem: Problem, grid) -> None:
    """A time of the problem outside the weather grid is a fault of the problem file (named key)."""
    t_lo, t_hi = float(grid.times_s[0]), float(grid.times_s[-1])
    t_end = T7_S + problem.glide_duration_s
    name = Path(str(grid.path)).name
    if problem.t0_s < t_lo - 1e-6:
        raise ProblemFileError(
            problem.path,
            "start.time_utc",
            f"{format_clock(problem.t0_s)} UTC is before the "
            f"weather grid {name} ({format_clock(t_lo)}-{format_clock(t_hi)})",
        )
    if t_end > t_hi + 1e-6:
        span = f"{format_clock(t_lo)}-{format_clock(t_hi)}"
        raise ProblemFileError(
            problem.path,
            "glide.duration_min",
            f"the flight ends at {format_clock(t_end)} UTC, after the weather grid {name} ({span})",
        )
