"""The problem file as a declarative model: one pydantic model per TOML section, and the top-level file.

Every key is declared once here, with its type, its range, its default and a description; the JSON Schema of
problem files (``schemas/problem.schema.json``) is generated from these models and the loader
(:func:`mh370nlp.inputs.problem.load_problem`) validates with them.  Units are part of the key names; a count
(``max_iter``) or a ratio (``tol``) has none.  Unknown keys are refused, and a key whose stem is known with
another unit suffix (``bank_rad``) is reported as a wrong unit.

Validation is strict: a number is a TOML integer or float (never a string), NaN and infinities are refused, and
an integer key refuses a fraction (an integral float such as ``200.0`` is taken as 200).  A fault is reported
as :class:`~pydantic_core.PydanticCustomError` of type ``"mh370nlp"`` whose context carries the fault text and,
for a fault found above the key it concerns, the key's dotted path below the failing model (``ctx["key"]``).
"""

from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..core.constants import T7_S
from ..core.timebase import format_clock, parse_utc
from ..models.satellite import ephemeris
from .fields import (  # noqa: F401 - re-exported: the model's value types and fault reports
    DEFAULT_HESSIAN,
    FAULT,
    MAX_AXIS_VALUES,
    UNIT_SUFFIXES,
    Table,
    UtcTime,
    fault,
    fault_parts,
    first_fault,
    integer,
    number,
    range_text,
    unknown_key,
    within,
)
from .parameters import (  # noqa: F401 - re-exported
    AXES,
    BOUNDS,
    EXTRA_PARAMETERS,
    NAVIGATIONS,
    PARAMETERS,
    SPEED2_KEYS,
    SPEED_KEYS,
    Box,
    Parameters,
    SweepBounds,
)
from .sections import (  # noqa: F401 - re-exported
    EXHAUSTION_WINDOW_UTC,
    AircraftSection,
    Cruise,
    Fuel,
    Glide,
    Observations,
    Satellite,
    Solver,
    Start,
    Sweep,
    Turn,
    Weather,
)


# ------------------------------------------------------------------------------------ the file
class ProblemFile(Table):
    """A problem file: a flight hypothesis (see problems/pleter2016.toml for an annotated example)."""

    model_config = ConfigDict(title="mh370nlp problem file")

    name: str = Field(min_length=1, description="short name, used in outputs")
    description: str = Field("", description="one line on the hypothesis")
    reference: str = Field("", description="where the hypothesis comes from")
    start: Start
    turn: Turn = Field(default_factory=Turn)
    cruise: Cruise
    observations: Observations = Field(default_factory=Observations)
    fuel: Fuel = Field(default_factory=Fuel)
    glide: Glide = Field(default_factory=Glide)
    aircraft: AircraftSection = Field(default_factory=AircraftSection)
    parameters: Parameters
    search: dict[str, Box] = Field(default_factory=dict, description="grid-method boxes [search.NAME]")
    sweep: Sweep = Field(default_factory=Sweep)
    solver: Solver = Field(default_factory=Solver)
    weather: Weather = Field(default_factory=Weather)
    satellite: Satellite = Field(default_factory=Satellite)

    @property
    def speed_key(self) -> str:
        return SPEED_KEYS[self.cruise.speed]

    def parameter_bounds(self) -> dict[str, tuple[float, float, bool]]:
        """File key -> (lower, upper, free) of the four parameters; FL defaults to cruise.fl held fixed."""
        out = {}
        for k in ("ttt_min", "tk_deg", self.speed_key, "fl"):
            b = getattr(self.parameters, k)
            out[k] = (self.cruise.fl, self.cruise.fl, False) if b is None else (b.lower, b.upper, b.free)
        return out

    @model_validator(mode="after")
    def _consistent(self):
        """The checks across sections, in the order of the file."""
        self._check_times()
        self._check_speed_keys()
        self._check_modes()
        bounds = self.parameter_bounds()
        lo, hi, free = bounds["fl"]
        if free and not lo <= self.cruise.fl <= hi:
            raise fault(f"{self.cruise.fl:g} outside parameters.fl [{lo:g}, {hi:g}]", "cruise.fl")
        for box, axes in self.search.items():
            _axes_within(axes, bounds, f"search.{box}", "[parameters]")
        sweep_bounds = dict(bounds)
        for k in bounds:
            b = getattr(self.sweep.bounds, k)
            if b is not None:
                sweep_bounds[k] = (b.lower, b.upper, b.free)
        for box, axes in self.sweep.starts.items():
            _axes_within(axes, sweep_bounds, f"sweep.starts.{box}", "[sweep] bounds over [parameters]")
        have = self.sweep.starts or self.search
        for b in self.sweep.boxes or ():
            if b not in have:
                raise fault(f"no start box {b!r} (have: {', '.join(have) or 'none'})", "sweep.boxes")
        for i, b in enumerate(self.sweep.region or ()):
            if b not in self.search:
                raise fault(f"no search box {b!r} (have: {', '.join(self.search) or 'none'})", f"sweep.region[{i}]")
        for b in self.sweep.region or self.search:
            self._check_screen_steps(b)
        for box, axes in self.sweep.screen.items():
            _axes_within(axes, sweep_bounds, f"sweep.screen.{box}", "[sweep] bounds over [parameters]")
        return self

    def _check_screen_steps(self, box: str) -> None:
        """The screen of a region box takes every n-th value of each axis: its spacing is a multiple of the step."""
        for k in ("ttt_min", "tk_deg", self.speed_key, "fl"):
            a, spacing = getattr(self.search[box], k), getattr(self.sweep.screen_steps, k)
            if a is None or spacing is None:
                continue
            ratio = spacing / a.step
            if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
                raise fault(
                    f"{spacing:g} is not a multiple of the step {a.step:g} of search.{box}.{k}",
                    f"sweep.screen_steps.{k}",
                )

    def _check_times(self) -> None:
        t0 = parse_utc(self.start.time_utc)
        eph = ephemeris(self.satellite.ephemeris)
        t_end = T7_S + 60.0 * self.glide.duration_min
        span = f"{format_clock(eph.t_min_s)}-{format_clock(eph.t_max_s)}"
        if not eph.t_min_s <= t0 <= eph.t_max_s:
            raise fault(f"{format_clock(t0)} UTC outside the {eph.name} ephemeris ({span})", "start.time_utc")
        if t0 >= T7_S:
            raise fault(f"{format_clock(t0)} UTC is not before the 7th arc (00:19:29)", "start.time_utc")
        if t_end > eph.t_max_s:
            raise fault(
                f"the glide ends at {format_clock(t_end)} UTC, past the {eph.name} ephemeris "
                f"({format_clock(eph.t_max_s)})",
                "glide.duration_min",
            )

    def _check_modes(self) -> None:
        g = self.glide
        if (g.cd0 is None) != (g.k2 is None):
            raise fault(
                "give the glide's drag polar whole: both cd0 and k2, or neither",
                "glide.k2" if g.k2 is None else "glide.cd0",
            )
        c, par = self.cruise, self.parameters
        if c.waypoint is not None and c.navigation != "great-circle":
            raise fault(f'a waypoint needs navigation = "great-circle", not {c.navigation!r}', "cruise.waypoint")
        for k in ("wp_lat_deg", "wp_lon_deg"):
            if getattr(par, k) is not None and c.waypoint is None:
                raise fault("a free waypoint needs cruise.waypoint (its start)", f"parameters.{k}")
        key2 = SPEED2_KEYS[c.speed]
        for k in SPEED2_KEYS.values():
            if getattr(par, k) is not None and (k != key2 or not c.speed_change):
                raise fault(
                    f"only with cruise.speed_change = true and cruise.speed = {c.speed!r} ({key2})", f"parameters.{k}"
                )
        if par.speed_change_min is not None and not c.speed_change:
            raise fault("only with cruise.speed_change = true", "parameters.speed_change_min")
        if c.speed_change:
            for k in (key2, "speed_change_min"):
                if getattr(par, k) is None:
                    raise fault("missing (required with cruise.speed_change = true)", f"parameters.{k}")

    def _check_speed_keys(self) -> None:
        key, mode = self.speed_key, self.cruise.speed
        if getattr(self.parameters, key) is None:
            raise fault(f"missing (required with cruise.speed = {mode!r})", f"parameters.{key}")
        for other in (k for k in SPEED_KEYS.values() if k != key):
            used = [f"parameters.{other}", f"sweep.bounds.{other}"] + [f"search.{b}.{other}" for b in self.search]
            used += [f"sweep.starts.{b}.{other}" for b in self.sweep.starts]
            used += [f"sweep.screen.{b}.{other}" for b in self.sweep.screen]
            if mode == "mach" and other == "tas_kt":
                used.append(f"sweep.cluster_tol.{other}")
            for dotted in used:
                table = self
                for part in dotted.split(".")[:-1]:
                    table = table[part] if isinstance(table, dict) else getattr(table, part)
                if getattr(table, other, None) is not None:
                    raise fault(f"not used with cruise.speed = {mode!r}; give {key}", dotted)


def _axes_within(axes: BaseModel, bounds: dict[str, tuple[float, float, bool]], where: str, what: str) -> None:
    for k, (lo, hi, _) in bounds.items():
        a = getattr(axes, k)
        if a is None:
            continue
        for end in ("lower", "upper"):
            v = getattr(a, end)
            if not lo - 1e-9 <= v <= hi + 1e-9:
                raise fault(f"{v:g} outside the bounds of {k} [{lo:g}, {hi:g}] in {what}", f"{where}.{k}.{end}")
