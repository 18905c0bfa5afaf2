"""Problem files: a flight hypothesis stated in TOML, read into an immutable :class:`Problem`.

Units are part of the key names (``bank_deg``, ``duration_min``, ``lat_deg``); a key with another unit suffix
is reported as a wrong unit.  Every fault names the key: an unknown key, a wrong type or unit, inverted
bounds, or a time outside the ephemeris or the weather.  See ``docs/cli.md`` for the full key list and
``problems/pleter2016.toml`` for an annotated example.
"""

from __future__ import annotations

import hashlib
import os
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..core.errors import ProblemFileError
from ..core.timebase import format_clock, parse_utc
from ..models.satellite import EPHEMERIDES, ephemeris

PARAMS = ("ttt_min", "tk_deg", "speed", "fl")
SPEED_KEYS = {"mach": "mach", "tas": "tas_kt"}
UNIT_SUFFIXES = ("deg", "rad", "min", "s", "h", "kt", "kts", "ms", "m_s", "km", "m", "ft", "nm", "us", "hz", "kg",
                 "t", "lb", "utc", "pct", "per_t2")  # fmt: skip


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
        import numpy as np

        n = int(round((self.upper - self.lower) / self.step)) + 1
        return np.round(self.lower + self.step * np.arange(n), 10)


DEFAULT_CLUSTER_TOL = {"ttt_min": 0.25, "tk_deg": 0.25, "speed": 0.003, "fl": 1.0}


@dataclass(frozen=True)
class SweepSettings:
    """The start grid of ``mh370nlp sweep`` and how optima are grouped.

    ``starts`` maps a box name to its axes (internal names: ttt_min, tk_deg, speed, fl); ``boxes`` lists the
    boxes a default sweep runs.  Two optima are the same solution when every parameter agrees within
    ``cluster_tol``.  ``bounds`` overrides the NLP bounds of [parameters] for the sweep (e.g. TK over all
    tracks, unwrapped: 111..471 deg covers both turn directions)."""

    starts: dict[str, dict[str, Axis]]
    boxes: tuple[str, ...]
    cluster_tol: dict[str, float]
    bounds: dict[str, Bound]
    threshold_km: float = 25.0
    timeout_s: float = 300.0
    retries: int = 1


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
    bounds: dict[str, Bound]
    search: dict[str, dict[str, Axis]]
    solver: dict[str, Any]
    weather_path: str | None
    weather_method: str
    weather_out_of_domain: str
    ephemeris: str
    bto_bias_us: float
    bfo_bias_hz: float
    bfo_bias_sigma_hz: float = 25.0
    sweep: SweepSettings | None = None

    @property
    def speed_key(self) -> str:
        """The name of the speed parameter in files and outputs: ``mach`` or ``tas_kt``."""
        return SPEED_KEYS[self.speed_mode]

    def param_key(self, internal: str) -> str:
        return self.speed_key if internal == "speed" else internal

    def default_start(self) -> dict[str, float]:
        """Start values: each parameter's ``start``, else the middle of its bounds (FL: the fixed value)."""
        out = {}
        for k in PARAMS:
            b = self.bounds[k]
            if not b.free:
                out[k] = self.fl if k == "fl" else (b.start if b.start is not None else b.lower)
            else:
                out[k] = b.start if b.start is not None else 0.5 * (b.lower + b.upper)
        return out


# ------------------------------------------------------------------------------------ the schema
# section -> key -> (kind, default).  kind: "num", "str", "bool", "time", "numlist", "bound", "axis".
_REQUIRED = object()
SCHEMA: dict[str, dict[str, tuple[str, Any]]] = {
    "": {"name": ("str", _REQUIRED), "description": ("str", ""), "reference": ("str", "")},
    "start": {
        "time_utc": ("time", _REQUIRED),
        "lat_deg": ("num", _REQUIRED),
        "lon_deg": ("num", _REQUIRED),
        "track_deg": ("num", _REQUIRED),
    },
    "turn": {"bank_deg": ("num", 25.0), "roll_in_s": ("num", 10.0), "roll_out_deg": ("num", 10.0)},
    "cruise": {"navigation": ("str", "constant-track"), "speed": ("str", "mach"), "fl": ("num", _REQUIRED)},
    "observations": {
        "select": ("str", "arcs 2-7"),
        "objective": ("str", "arc-distance"),
        "bfo_select": ("str", "19:41-00:12"),
        "handshakes": ("str", ""),
    },
    "fuel": {
        "constraint": ("str", "hard"),
        "soft_weight_per_t2": ("num", 100.0),
        "confirmed_within_pct": ("num", 1.0),
    },
    "glide": {"duration_min": ("num", 9.0), "locus_turn_rates_deg_s": ("numlist", None)},
    "parameters": {
        "ttt_min": ("bound", _REQUIRED),
        "tk_deg": ("bound", _REQUIRED),
        "mach": ("bound", None),
        "tas_kt": ("bound", None),
        "fl": ("bound", None),
    },  # fmt: skip
    "search": {},  # tables of axes, checked separately
    "sweep": {
        "threshold_km": ("num", 25.0),
        "timeout_s": ("num", 300.0),
        "retries": ("num", 1),
        "boxes": ("strlist", None),
    },
    "solver": {
        "hessian": ("str", "gauss-newton"),
        "max_iter": ("num", 200),
        "tol": ("num", 1e-8),
        "max_step_s": ("num", 10.0),
        "steps_per_interval": ("num", 20),
    },
    "weather": {"path": ("str", ""), "method": ("str", "linear"), "out_of_domain": ("str", "raise")},
    "satellite": {
        "ephemeris": ("str", "table4"),
        "bto_bias_us": ("num", -495679.0),
        "bfo_bias_hz": ("num", 150.0),
        "bfo_bias_sigma_hz": ("num", 25.0),
    },
}
CHOICES = {
    ("cruise", "navigation"): ("constant-track",),
    ("cruise", "speed"): ("mach", "tas"),
    ("observations", "objective"): ("arc-distance", "bto", "bto+bfo"),
    ("fuel", "constraint"): ("hard", "soft", "off"),
    ("solver", "hessian"): ("gauss-newton", "limited-memory", "exact"),
    ("weather", "method"): ("linear", "smooth"),
    ("weather", "out_of_domain"): ("raise", "clamp"),
    ("satellite", "ephemeris"): EPHEMERIDES,
}
BOUND_KEYS = ("lower", "upper", "free", "start")
AXIS_KEYS = ("lower", "upper", "step")
_UNIT_RE = re.compile(r"^(?P<stem>.+?)_(?P<unit>[a-z0-9]+(?:_[a-z0-9]+)?)$")


def _stem(key: str) -> tuple[str, str | None]:
    for suf in sorted(UNIT_SUFFIXES, key=len, reverse=True):
        if key.endswith("_" + suf):
            return key[: -len(suf) - 1], suf
    return key, None


def _unknown(path, dotted: str, key: str, allowed) -> ProblemFileError:
    stem, unit = _stem(key)
    for a in allowed:
        astem, aunit = _stem(a)
        if unit and aunit and astem == stem and aunit != unit:
            return ProblemFileError(path, dotted, f"wrong unit '{unit}': use '{a}' (units are part of key names)")
    return ProblemFileError(path, dotted, f"unknown key (allowed here: {', '.join(sorted(allowed))})")


def _num(path, dotted, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return _fail(path, dotted, f"expected a number, got {type(value).__name__} {value!r}")
    if value != value:  # NaN
        return _fail(path, dotted, "NaN is not allowed")
    return float(value)


def _fail(path, dotted, fault):
    raise ProblemFileError(path, dotted, fault)


def _check_value(path, section, key, kind, value):
    dotted = f"{section}.{key}" if section else key
    if kind == "num":
        return _num(path, dotted, value)
    if kind == "str":
        if not isinstance(value, str):
            _fail(path, dotted, f"expected a string, got {type(value).__name__} {value!r}")
        choices = CHOICES.get((section, key))
        if choices and value not in choices:
            _fail(path, dotted, f"{value!r} is not one of {', '.join(choices)}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            _fail(path, dotted, f"expected true or false, got {value!r}")
        return value
    if kind == "time":
        if not isinstance(value, str):
            _fail(path, dotted, f'expected a UTC time string like "18:22:00", got {value!r}')
        try:
            return parse_utc(value)
        except ValueError as exc:
            _fail(path, dotted, str(exc))
    if kind == "strlist":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            _fail(path, dotted, f"expected a list of strings, got {value!r}")
        return tuple(value)
    if kind == "numlist":
        if not isinstance(value, list):
            _fail(path, dotted, f"expected a list of numbers, got {value!r}")
        return tuple(_num(path, f"{dotted}[{i}]", v) for i, v in enumerate(value))
    if kind == "bound":
        return _bound(path, dotted, value)
    raise AssertionError(kind)


def _bound(path, dotted, value) -> Bound:
    if not isinstance(value, dict):
        _fail(path, dotted, "expected a table {lower = .., upper = .., free = .., start = ..}")
    for k in value:
        if k not in BOUND_KEYS:
            raise _unknown(path, f"{dotted}.{k}", k, BOUND_KEYS)
    if "lower" not in value or "upper" not in value:
        _fail(path, dotted, "needs both lower and upper")
    lo, hi = _num(path, f"{dotted}.lower", value["lower"]), _num(path, f"{dotted}.upper", value["upper"])
    if lo > hi:
        _fail(path, dotted, f"inverted bounds: lower {lo:g} > upper {hi:g}")
    free = value.get("free", True)
    if not isinstance(free, bool):
        _fail(path, f"{dotted}.free", f"expected true or false, got {free!r}")
    start = value.get("start")
    if start is not None:
        start = _num(path, f"{dotted}.start", start)
        if not lo <= start <= hi:
            _fail(path, f"{dotted}.start", f"{start:g} outside [{lo:g}, {hi:g}]")
    return Bound(lo, hi, free, start)


def _axis(path, dotted, value) -> Axis:
    if not isinstance(value, dict):
        _fail(path, dotted, "expected a table {lower = .., upper = .., step = ..}")
    for k in value:
        if k not in AXIS_KEYS:
            raise _unknown(path, f"{dotted}.{k}", k, AXIS_KEYS)
    for k in AXIS_KEYS:
        if k not in value:
            _fail(path, dotted, f"needs {', '.join(AXIS_KEYS)}")
    lo, hi, st = (_num(path, f"{dotted}.{k}", value[k]) for k in AXIS_KEYS)
    if lo > hi:
        _fail(path, dotted, f"inverted bounds: lower {lo:g} > upper {hi:g}")
    if st <= 0:
        _fail(path, f"{dotted}.step", f"step must be positive, got {st:g}")
    return Axis(lo, hi, st)


def _internal(key: str, speed_key: str | None = None) -> str:
    return "speed" if key in ("mach", "tas_kt") else key


def _sweep_tables(path, starts, tol, bounds):
    names = ("ttt_min", "tk_deg", "mach", "tas_kt", "fl")
    out_starts: dict[str, dict[str, Axis]] = {}
    if not isinstance(starts, dict):
        _fail(path, "sweep.starts", "expected tables of axes, e.g. [sweep.starts.refined]")
    for box, axes in starts.items():
        if not isinstance(axes, dict):
            _fail(path, f"sweep.starts.{box}", "expected a table of axes")
        out_starts[box] = {}
        for k, v in axes.items():
            if k not in names:
                raise _unknown(path, f"sweep.starts.{box}.{k}", k, names)
            out_starts[box][k] = _axis(path, f"sweep.starts.{box}.{k}", v)
    out_tol = {}
    for k, v in (tol or {}).items():
        if k not in names:
            raise _unknown(path, f"sweep.cluster_tol.{k}", k, names)
        out_tol[_internal(k)] = _num(path, f"sweep.cluster_tol.{k}", v)
        if out_tol[_internal(k)] <= 0:
            _fail(path, f"sweep.cluster_tol.{k}", "must be positive")
    out_bounds = {}
    for k, v in (bounds or {}).items():
        if k not in names:
            raise _unknown(path, f"sweep.bounds.{k}", k, names)
        out_bounds[_internal(k)] = _bound(path, f"sweep.bounds.{k}", v)
    return out_starts, out_tol, out_bounds


def _sweep_settings(path, vals, tables, search, speed_key) -> SweepSettings:
    starts, tol, bounds = tables
    if not starts:  # no start grid given: start from every point of the search boxes
        starts = {k: dict(v) for k, v in search.items()}
    other = "tas_kt" if speed_key == "mach" else "mach"
    for box, axes in starts.items():
        if other in axes:
            _fail(path, f"sweep.starts.{box}.{other}", f"not used with this speed mode; give {speed_key}")
    starts = {box: {_internal(k): a for k, a in axes.items()} for box, axes in starts.items()}
    boxes = vals.get(("sweep", "boxes")) or tuple(starts)
    for b in boxes:
        if b not in starts:
            _fail(path, "sweep.boxes", f"no start box {b!r} (have: {', '.join(starts) or 'none'})")
    retries = vals.get(("sweep", "retries"), 1)
    return SweepSettings(
        starts=starts,
        boxes=tuple(boxes),
        cluster_tol={**DEFAULT_CLUSTER_TOL, **tol},
        bounds=bounds,
        threshold_km=vals.get(("sweep", "threshold_km"), 25.0),
        timeout_s=vals.get(("sweep", "timeout_s"), 300.0),
        retries=int(retries),
    )


def load_problem(path: str | Path) -> Problem:
    """Read and check a problem file.  Raises :class:`ProblemFileError` naming the key and the fault."""
    path = Path(path)
    try:
        raw_bytes = path.read_bytes()
    except FileNotFoundError:
        raise ProblemFileError(path, "(file)", "no such file") from None
    except OSError as exc:
        raise ProblemFileError(path, "(file)", exc.strerror or str(exc)) from None
    try:
        doc = tomllib.loads(raw_bytes.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ProblemFileError(path, "(syntax)", f"not valid TOML: {exc}") from None

    vals: dict[tuple[str, str], Any] = {}
    for key, value in doc.items():
        if isinstance(value, dict) and key in SCHEMA and key != "":
            continue
        if key not in SCHEMA[""]:
            raise _unknown(path, key, key, [*SCHEMA[""], *(s for s in SCHEMA if s)])
        vals[("", key)] = _check_value(path, "", key, SCHEMA[""][key][0], value)
    search: dict[str, dict[str, Axis]] = {}
    sweep_tables: list = [({}, {}, {})]
    for section, spec in SCHEMA.items():
        if not section:
            continue
        table = doc.get(section, {})
        if not isinstance(table, dict):
            _fail(path, section, "expected a table")
        if section == "search":
            for box, axes in table.items():
                if not isinstance(axes, dict):
                    _fail(path, f"search.{box}", "expected a table of axes")
                search[box] = {}
                for k, v in axes.items():
                    if k not in ("ttt_min", "tk_deg", "mach", "tas_kt", "fl"):
                        raise _unknown(path, f"search.{box}.{k}", k, ("ttt_min", "tk_deg", "mach", "tas_kt", "fl"))
                    search[box][k] = _axis(path, f"search.{box}.{k}", v)
            continue
        if section == "sweep":
            table = dict(table)
            sweep_tables[:] = [
                _sweep_tables(path, table.pop("starts", {}), table.pop("cluster_tol", {}), table.pop("bounds", {}))
            ]
        for k, v in table.items():
            if k not in spec:
                raise _unknown(
                    path,
                    f"{section}.{k}",
                    k,
                    [*spec, "starts", "cluster_tol", "bounds"] if section == "sweep" else spec,
                )
            vals[(section, k)] = _check_value(path, section, k, spec[k][0], v)
        for k, (_, default) in spec.items():
            if (section, k) not in vals:
                if default is _REQUIRED:
                    _fail(path, f"{section}.{k}", "missing (required)")
                vals[(section, k)] = default
    for k, (_, default) in SCHEMA[""].items():
        if ("", k) not in vals:
            if default is _REQUIRED:
                _fail(path, k, "missing (required)")
            vals[("", k)] = default

    def g(section, key):
        return vals[(section, key)]

    speed_mode = g("cruise", "speed")
    speed_key = SPEED_KEYS[speed_mode]
    other = "tas_kt" if speed_key == "mach" else "mach"
    if g("parameters", speed_key) is None:
        _fail(path, f"parameters.{speed_key}", f"missing (required with cruise.speed = {speed_mode!r})")
    if g("parameters", other) is not None:
        _fail(path, f"parameters.{other}", f"not used with cruise.speed = {speed_mode!r}; give {speed_key}")
    fl = g("cruise", "fl")
    fl_bound = g("parameters", "fl") or Bound(fl, fl, False)
    if fl_bound.free and not fl_bound.lower <= fl <= fl_bound.upper:
        _fail(path, "cruise.fl", f"{fl:g} outside parameters.fl [{fl_bound.lower:g}, {fl_bound.upper:g}]")
    bounds = {
        "ttt_min": g("parameters", "ttt_min"),
        "tk_deg": g("parameters", "tk_deg"),
        "speed": g("parameters", speed_key),
        "fl": fl_bound,
    }
    for box, axes in search.items():
        if other in axes:
            _fail(path, f"search.{box}.{other}", f"not used with cruise.speed = {speed_mode!r}")
    for k, lim in (("solver.max_step_s", (0.1, 10.0)), ("solver.steps_per_interval", (1, 200))):
        v = g(*k.split("."))
        if not lim[0] <= v <= lim[1]:
            _fail(path, k, f"{v:g} outside [{lim[0]:g}, {lim[1]:g}]")
    if not 0.0 < g("turn", "bank_deg") < 60.0:
        _fail(path, "turn.bank_deg", "must lie in (0, 60) deg")
    if g("glide", "duration_min") < 0:
        _fail(path, "glide.duration_min", "must not be negative")
    for k in ("roll_in_s", "roll_out_deg"):
        if g("turn", k) <= 0:
            _fail(path, f"turn.{k}", "must be positive")

    t0 = g("start", "time_utc")
    eph = ephemeris(g("satellite", "ephemeris"))
    t_end = _t7_s() + 60.0 * g("glide", "duration_min")
    if not eph.t_min_s <= t0 <= eph.t_max_s:
        _fail(path, "start.time_utc", f"{format_clock(t0)} UTC outside the {eph.name} ephemeris "
              f"({format_clock(eph.t_min_s)}-{format_clock(eph.t_max_s)})")  # fmt: skip
    if t0 >= _t7_s():
        _fail(path, "start.time_utc", f"{format_clock(t0)} UTC is not before the 7th arc (00:19:29)")
    if t_end > eph.t_max_s:
        _fail(path, "glide.duration_min", f"the glide ends at {format_clock(t_end)} UTC, past the "
              f"{eph.name} ephemeris ({format_clock(eph.t_max_s)})")  # fmt: skip
    if not -90 <= g("start", "lat_deg") <= 90:
        _fail(path, "start.lat_deg", "must lie in [-90, 90]")
    rates = g("glide", "locus_turn_rates_deg_s")
    if rates is None:
        rates = tuple(round(-1.5 + 0.25 * i, 3) for i in range(13))
    hs = g("observations", "handshakes") or None
    wpath = g("weather", "path") or None
    if hs is not None:
        hs = str((path.parent / hs).resolve()) if not os.path.isabs(hs) else hs
    if wpath is not None:
        wpath = str((path.parent / wpath).resolve()) if not os.path.isabs(wpath) else wpath
    return Problem(
        path=str(path),
        sha256=hashlib.sha256(raw_bytes).hexdigest(),
        name=g("", "name"),
        description=g("", "description"),
        reference=g("", "reference"),
        t0_s=t0,
        lat0_deg=g("start", "lat_deg"),
        lon0_deg=g("start", "lon_deg"),
        track0_deg=g("start", "track_deg"),
        bank_deg=g("turn", "bank_deg"),
        roll_in_s=g("turn", "roll_in_s"),
        roll_out_deg=g("turn", "roll_out_deg"),
        speed_mode=speed_mode,
        fl=fl,
        select=g("observations", "select"),
        bfo_select=g("observations", "bfo_select"),
        objective=g("observations", "objective"),
        handshakes_path=hs,
        fuel_constraint=g("fuel", "constraint"),
        fuel_soft_weight_per_t2=g("fuel", "soft_weight_per_t2"),
        fuel_confirmed_pct=g("fuel", "confirmed_within_pct"),
        glide_duration_s=60.0 * g("glide", "duration_min"),
        glide_locus_turn_rates_deg_s=tuple(rates),
        bounds=bounds,
        search=search,
        solver={k: g("solver", k) for k in SCHEMA["solver"]},
        weather_path=wpath,
        weather_method=g("weather", "method"),
        weather_out_of_domain=g("weather", "out_of_domain"),
        ephemeris=eph.name,
        bto_bias_us=g("satellite", "bto_bias_us"),
        bfo_bias_hz=g("satellite", "bfo_bias_hz"),
        bfo_bias_sigma_hz=g("satellite", "bfo_bias_sigma_hz"),
        sweep=_sweep_settings(path, vals, sweep_tables[0], search, speed_key),
    )


def _t7_s() -> float:
    from ..core.constants import T7_S

    return T7_S


def resolve_weather_path(problem: Problem, cli_value: str | None = None) -> str:
    """The weather file to use: ``--weather``, else ``$MH370NLP_WEATHER``, else the problem's [weather] path."""
    for value in (cli_value, os.environ.get("MH370NLP_WEATHER")):
        if value:
            return value
    if problem.weather_path:
        return problem.weather_path
    raise ProblemFileError(
        problem.path, "weather.path", "no weather given: use --weather PATH, set MH370NLP_WEATHER, or set weather.path"
    )


def check_against_weather(problem: Problem, grid) -> None:
    """A time of the problem outside the weather grid is a fault of the problem file (named key)."""
    t_lo, t_hi = float(grid.times_s[0]), float(grid.times_s[-1])
    t_end = _t7_s() + problem.glide_duration_s
    name = Path(str(grid.path)).name
    if problem.t0_s < t_lo - 1e-6:
        raise ProblemFileError(problem.path, "start.time_utc", f"{format_clock(problem.t0_s)} UTC is before the "
                               f"weather grid {name} ({format_clock(t_lo)}-{format_clock(t_hi)})")  # fmt: skip
    if t_end > t_hi + 1e-6:
        span = f"{format_clock(t_lo)}-{format_clock(t_hi)}"
        raise ProblemFileError(
            problem.path,
            "glide.duration_min",
            f"the flight ends at {format_clock(t_end)} UTC, after the weather grid {name} ({span})",
        )
