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

import dataclasses
import math
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, create_model, model_validator

from ..core.constants import BFO_BIAS_HZ, BTO_BIAS_US, SPEED2_PARAM_KEYS, SPEED_PARAM_KEYS, T7_S
from ..core.timebase import format_clock, parse_utc
from ..models.aircraft import Aircraft, FuelBookkeeping
from ..models.satellite import EPHEMERIDES, ephemeris
from .fields import (  # noqa: F401 - re-exported: the model's value types and fault reports
    DEFAULT_HESSIAN,
    FAULT,
    MAX_AXIS_VALUES,
    UNIT_SUFFIXES,
    Table,
    UtcTime,
    fault,
    first_fault,
    integer,
    number,
    range_text,
    unknown_key,
    within,
)

# ----------------------------------------------------------------- the four decision variables
# file key -> (unit, description, range); the range holds the bounds, the starts and the search axes
PARAMETERS: dict[str, tuple[str, str, dict[str, float]]] = {
    "ttt_min": ("min", "time of the turn after start.time_utc (the straight leg's duration)", {"ge": 0.0, "le": 720.0}),
    "tk_deg": ("deg", "true track after the turn, unwrapped: below start.track_deg the turn is to the left, above "
               "it to the right", {"ge": -360.0, "le": 720.0}),
    "mach": ("-", "cruise Mach number (cruise.speed = \"mach\"); subsonic", {"gt": 0.0, "lt": 1.0}),
    "tas_kt": ("kt", "cruise true airspeed (cruise.speed = \"tas\")", {"gt": 0.0, "le": 700.0}),
    "cas_kt": ("kt", "cruise calibrated airspeed (cruise.speed = \"cas\")", {"gt": 0.0, "le": 500.0}),
    "fl": ("FL", "cruise flight level, hundreds of ft", {"ge": 0.0, "le": 500.0}),
}  # fmt: skip
# the decision variables of some hypotheses only: a speed that changes once, LNAV direct to a waypoint
EXTRA_PARAMETERS: dict[str, tuple[str, str, dict[str, float]]] = {
    "mach2": ("-", "Mach after the speed change (cruise.speed_change)", {"gt": 0.0, "lt": 1.0}),
    "tas2_kt": ("kt", "true airspeed after the speed change (cruise.speed_change)", {"gt": 0.0, "le": 700.0}),
    "cas2_kt": ("kt", "calibrated airspeed after the speed change (cruise.speed_change)", {"gt": 0.0, "le": 500.0}),
    "speed_change_min": ("min", "time of the speed change after start.time_utc", {"ge": 0.0, "le": 720.0}),
    "wp_lat_deg": ("deg", "latitude of the direct-to waypoint (cruise.waypoint), a decision variable",
                   {"ge": -90.0, "le": 90.0}),
    "wp_lon_deg": ("deg", "longitude of the direct-to waypoint (cruise.waypoint), a decision variable",
                   {"ge": -360.0, "le": 360.0}),
}  # fmt: skip
SPEED_KEYS, SPEED2_KEYS = SPEED_PARAM_KEYS, SPEED2_PARAM_KEYS  # cruise.speed -> the speed parameter's key
NAVIGATIONS = ("constant-track", "great-circle", "constant-heading", "constant-magnetic-heading",
               "constant-magnetic-track")  # fmt: skip


class _Bound(Table):
    @model_validator(mode="after")
    def _ordered(self):
        lo, hi, start = self.lower, self.upper, self.start
        if lo > hi:
            raise fault(f"inverted bounds: lower {lo:g} > upper {hi:g}")
        if start is not None and not lo <= start <= hi:
            raise fault(f"{start:g} outside [{lo:g}, {hi:g}]", "start")
        return self


class _Axis(Table):
    @model_validator(mode="after")
    def _divides(self):
        lo, hi, step = self.lower, self.upper, self.step
        if lo > hi:
            raise fault(f"inverted bounds: lower {lo:g} > upper {hi:g}")
        ratio = (hi - lo) / step
        n = round(ratio)
        if abs(ratio - n) > 1e-9 * max(1.0, ratio):
            below = lo + math.floor(ratio) * step
            raise fault(f"step {step:g} does not divide upper - lower = {hi - lo:g} (the values would stop at "
                        f"{below:g} or pass upper at {below + step:g}): change upper or step", "step")  # fmt: skip
        if n + 1 > MAX_AXIS_VALUES:
            raise fault(f"step {step:g} gives {n + 1} values, more than {MAX_AXIS_VALUES}", "step")
        return self


def _per_parameter(kind: str, key: str):
    """The table ``Bound_<key>`` ({lower, upper, free, start}) or ``Axis_<key>`` ({lower, upper, step})."""
    unit, desc, lim = {**PARAMETERS, **EXTRA_PARAMETERS}[key]
    value = number(unit, desc, **lim)
    if kind == "Bound":
        base, doc = _Bound, f"Bounds of {key}: lower <= start <= upper; free = false holds it fixed."
        extra = {
            "free": (bool, Field(True, description="a decision variable of the NLP (false: held fixed)")),
            "start": (value | None, Field(None, description=f"start value (default: mid-bounds) [{unit}]")),
        }
    else:
        base, doc = _Axis, f"An axis of {key}: lower..upper inclusive in steps of step (the step divides the range)."
        extra = {"step": (number(unit, "spacing of the axis; divides upper - lower", gt=0.0, le=1000.0), ...)}
    return create_model(f"{kind}_{key}", __base__=base, __doc__=doc, lower=(value, ...), upper=(value, ...), **extra)


BOUNDS = {k: _per_parameter("Bound", k) for k in (*PARAMETERS, *EXTRA_PARAMETERS)}
AXES = {k: _per_parameter("Axis", k) for k in PARAMETERS}


def _optional_per_parameter(name: str, doc: str, models: dict, required=()) -> type[Table]:
    return create_model(
        name,
        __base__=Table,
        __doc__=doc,
        **{k: (m, ...) if k in required else (m | None, None) for k, m in models.items()},
    )


Parameters = _optional_per_parameter(
    "Parameters", "[parameters]: the decision variables of the NLP and their bounds (give mach, tas_kt or cas_kt, "
    "as cruise.speed says; fl defaults to cruise.fl held fixed; the speed after a change and its time with "
    "cruise.speed_change; wp_lat_deg and wp_lon_deg to make a direct-to waypoint free).", BOUNDS,
    required=("ttt_min", "tk_deg"))  # fmt: skip
Box = _optional_per_parameter("Box", "A search box or a start box: one axis per parameter.", AXES)
SweepBounds = _optional_per_parameter(
    "SweepBounds",
    "[sweep] bounds: NLP bounds of the sweep over those of [parameters].",
    {k: BOUNDS[k] for k in PARAMETERS},
)


# ------------------------------------------------------------------------------------ sections
class Start(Table):
    """[start]: the state at the start time (the last military radar fix)."""

    time_utc: UtcTime
    lat_deg: number("deg", "latitude, north positive", ge=-90.0, le=90.0)
    lon_deg: number("deg", "longitude, east positive", ge=-360.0, le=360.0)
    track_deg: number("deg", "true track of the straight leg", ge=0.0, le=360.0)


class Turn(Table):
    """[turn]: the coordinated turn onto the track tk_deg."""

    bank_deg: number("deg", "bank angle; turn rate g tan(bank) / TAS", gt=0.0, lt=60.0) = 25.0
    roll_in_s: number("s", "smoothing of the turn's start (logistic width)", gt=0.0, le=600.0) = 10.0
    roll_out_deg: number("deg", "smoothing of the roll-out onto the track (tanh width)", gt=0.0, le=90.0) = 10.0


class Waypoint(Table):
    """A waypoint of LNAV's direct-to (cruise.navigation = "great-circle")."""

    lat_deg: number("deg", "latitude, north positive", ge=-90.0, le=90.0)
    lon_deg: number("deg", "longitude, east positive", ge=-360.0, le=360.0)


class Cruise(Table):
    """[cruise]: the lateral and speed modes after the turn, and the flight level when it is held fixed."""

    navigation: Literal[NAVIGATIONS] = Field(
        "constant-track", description="constant-track (rhumb line, crosswind corrected), great-circle (LNAV: on the "
        "initial course tk_deg, or direct to cruise.waypoint), constant-heading (no crosswind correction), "
        "constant-magnetic-heading or constant-magnetic-track (tk_deg magnetic, WMM2010 declination)"
    )  # fmt: skip
    speed: Literal["mach", "tas", "cas"] = Field(
        "mach",
        description="held constant: Mach, true or calibrated airspeed (at a held FL a constant CAS is a constant Mach)",
    )
    speed_change: bool = Field(False, description="the speed changes once, at parameters.speed_change_min")
    waypoint: Waypoint | None = Field(None, description="great-circle direct to this waypoint (its start when "
                                      "parameters.wp_lat_deg/wp_lon_deg make it a decision variable)")  # fmt: skip
    fl: number("FL", "flight level when fl is held fixed, hundreds of ft", ge=0.0, le=500.0)


class Observations(Table):
    """[observations]: which handshakes the objective uses, and how."""

    select: str = Field("arcs 2-7", description='BTO handshakes of the fit, e.g. "arcs 2-7"')
    objective: Literal["arc-distance", "bto", "bto+bfo"] = Field(
        "arc-distance", description="sum of squared arc distances (km), BTO residuals over sigma, or BTO+BFO"
    )
    bfo_select: str = Field("19:41-00:12", description="BFO handshakes (objective bto+bfo, and the BFO RMS)")
    handshakes: str = Field("", description="a handshake table CSV, relative to this file (default: the shipped)")


def _default(cls, name: str) -> Any:
    """The default of a field of a model dataclass (declared once, in mh370nlp.models)."""
    return next(f.default for f in dataclasses.fields(cls) if f.name == name)


def _clock(t_s: float) -> str:
    return format_clock(t_s)


EXHAUSTION_WINDOW_UTC = ("00:11:00", "00:19:29.416")  # exhaustion = "free": after arc 6, no later than t7


def _exhaustion(text: str) -> str:
    if text in ("t7", "free"):
        return text
    try:
        t = parse_utc(text)
    except ValueError:
        raise fault(f'{text!r} is not "t7", "free" or a UTC time like "00:17:30"') from None
    lo, hi = (parse_utc(x) for x in EXHAUSTION_WINDOW_UTC)
    if not lo <= t <= hi:
        window = "-".join(EXHAUSTION_WINDOW_UTC)
        raise fault(f"{format_clock(t)} UTC outside {window} (after arc 6, no later than the 7th arc)")
    return text


class Fuel(Table):
    """[fuel]: when the fuel ran out, and the paper's fuel count up to the radar fix (METHOD.md 7)."""

    exhaustion: Annotated[str, AfterValidator(_exhaustion)] = Field(
        "t7", description='when the engines stop: "t7" (00:19:29, the paper\'s), a UTC time such as "00:17:30", or '
        f'"free" (a decision variable in {EXHAUSTION_WINDOW_UTC[0]}-{EXHAUSTION_WINDOW_UTC[1]}); the aircraft then '
        "descends unpowered through the 7th arc"
    )  # fmt: skip
    constraint: Literal["hard", "soft", "off"] = Field(
        "hard", description="fuel exhausted at that time: an equality, a weighted term, or only reported"
    )
    soft_weight_per_t2: number(
        "km^2/t^2", "weight of (fuel at t7 in t)^2 in the objective when soft", ge=0.0, le=1e6
    ) = 100.0
    confirmed_within_pct: number(
        "%", "a fuel error within +- this share of t_A -> t7 counts as fuel-confirmed", gt=0.0, le=100.0
    ) = 1.0
    takeoff_utc: UtcTime = _clock(_default(FuelBookkeeping, "t_takeoff_s"))
    fuel_at_takeoff_kg: number("kg", "fuel at take-off (at engine start, less the taxi fuel)", gt=0.0, le=2e5) = (
        _default(FuelBookkeeping, "fuel_at_takeoff_kg")
    )
    acars_utc: UtcTime = _clock(_default(FuelBookkeeping, "t_acars_s"))
    fuel_at_acars_kg: number("kg", "fuel at the last ACARS report t_A", gt=0.0, le=2e5) = _default(
        FuelBookkeeping, "fuel_at_acars_kg"
    )
    average_flow_kg_h: number("kg/h", "average fuel flow from take-off on (FF_avg)", gt=0.0, le=1e5) = _default(
        FuelBookkeeping, "average_flow_kg_h"
    )
    takeoff_climb_ft: number("ft", "height the take-off leg climbs (the field to the ACARS level)", gt=0.0,
                             le=60000.0) = _default(FuelBookkeeping, "takeoff_climb_ft")  # fmt: skip
    acars_fl: number("FL", "flight level at t_A", ge=0.0, le=500.0) = _default(FuelBookkeeping, "acars_fl")
    manoeuvre_fl: list[number("FL", "a level of the manoeuvres between t_A and the radar fix", ge=0.0, le=500.0)] = (
        Field(list(_default(FuelBookkeeping, "manoeuvre_fl")), description="the manoeuvres' levels after t_A, "
              "in order, before the climb to the cruise FL [FL]")
    )  # fmt: skip


Temperature = Literal["real", "isa", "isa-no-tropopause"]


class AircraftSection(Table):
    """[aircraft]: every number of the aircraft and fuel-flow model (mh370nlp.models.aircraft.Aircraft)."""

    wing_area_m2: number("m^2", "reference wing area S", gt=0.0, le=2000.0) = _default(Aircraft, "wing_area_m2")
    cd0: number("-", "zero-lift drag coefficient C_D0", gt=0.0, le=0.5) = _default(Aircraft, "cd0")
    k2: number("-", "induced-drag factor K2", gt=0.0, le=1.0) = _default(Aircraft, "k2")
    cl_alpha_per_rad: number("1/rad", "lift-curve slope C_La", gt=0.0, le=20.0) = _default(Aircraft, "cl_alpha_per_rad")
    alpha_cl0_deg: number("deg", "zero-lift angle of attack", ge=-20.0, le=20.0) = _default(Aircraft, "alpha_cl0_deg")
    thrust_inclination_deg: number("deg", "thrust inclination tau", ge=-20.0, le=20.0) = _default(
        Aircraft, "thrust_inclination_deg"
    )
    ff0_kg_h: number("kg/h", "fuel flow per engine: constant term", ge=-1e4, le=1e4) = _default(Aircraft, "ff0_kg_h")
    ff_mass_kg_h_per_kg: number("kg/h/kg", "fuel flow per engine: per kg of mass", ge=-1.0, le=1.0) = _default(
        Aircraft, "ff_mass_kg_h_per_kg"
    )
    ff_thrust_kg_h_per_n: number("kg/h/N", "fuel flow per engine: per N of total thrust", ge=-1.0, le=1.0) = _default(
        Aircraft, "ff_thrust_kg_h_per_n"
    )
    drag_rise_factor: number("-", "compressibility drag: times Lock's 20 (M - M_crit)^4 (0: none)", ge=0.0,
                             le=100.0) = _default(Aircraft, "drag_rise_factor")  # fmt: skip
    drag_rise_mcrit: number("Mach", "critical Mach number at C_L = 0", ge=0.3, le=1.2) = _default(
        Aircraft, "drag_rise_mcrit"
    )
    drag_rise_mcrit_per_cl: number("Mach", "fall of the critical Mach per unit C_L (Korn's equation)", ge=0.0,
                                   le=2.0) = _default(Aircraft, "drag_rise_mcrit_per_cl")  # fmt: skip
    engines: integer("engines burning the fuel flow each", ge=1, le=8) = _default(Aircraft, "engines")
    zero_fuel_mass_kg: number("kg", "zero-fuel mass", gt=0.0, le=1e6) = _default(Aircraft, "zero_fuel_mass_kg")
    tas_temperature: Temperature = Field(
        _default(Aircraft, "tas_temperature"), description="temperature of Mach -> TAS: the weather's real air "
        "temperature, the ISA's at the FL, or the ISA troposphere's lapse continued above 11 km"
    )  # fmt: skip
    density_temperature: Temperature = Field(
        _default(Aircraft, "density_temperature"), description="temperature of the air density (same choices)"
    )


TurnRate = number("deg/s", "turn rate of one glide of the locus", ge=-10.0, le=10.0)


class Glide(Table):
    """[glide]: the engines-out glide after the 7th arc."""

    descent: Literal["paper", "best-glide"] = Field(
        "paper", description="paper: reaches the sea duration_min after t7 (the sink rate follows); best-glide: "
        "sink TAS/(L/D)max, however long it takes"
    )  # fmt: skip
    duration_min: number("min", "the paper descent: t7 to the sea at point E", gt=0.0, le=60.0) = 9.0
    cd0: (
        number(
            "-",
            "C_D0 of the best-glide descent's drag polar (default: [aircraft] cd0; give it with k2 when the "
            "aircraft's polar is an effective one, calibrated to fuel burn)",
            gt=0.0,
            le=0.5,
        )
        | None
    ) = None
    k2: number("-", "K2 of the best-glide descent's drag polar (default: [aircraft] k2)", gt=0.0,
               le=1.0) | None = None  # fmt: skip
    locus_turn_rates_deg_s: list[TurnRate] = Field(
        [round(-1.5 + 0.25 * i, 3) for i in range(13)],
        description="turn rates of the glides of the end-point locus E* [deg/s]",
    )


ClusterTol = create_model(
    "ClusterTol",
    __base__=Table,
    __doc__="[sweep] cluster_tol: two optima are one solution when every parameter agrees within these.",
    ttt_min=(number("min", "TTT tolerance", gt=0.0, le=60.0), 0.25),
    tk_deg=(number("deg", "TK tolerance", gt=0.0, le=90.0), 0.25),
    mach=(number("-", "Mach tolerance", gt=0.0, le=0.1), 0.003),
    tas_kt=(number("kt", "TAS tolerance (default: the number of mach's)", gt=0.0, le=50.0) | None, None),
    cas_kt=(number("kt", "CAS tolerance (default: the number of mach's)", gt=0.0, le=50.0) | None, None),
    fl=(number("FL", "FL tolerance", gt=0.0, le=100.0), 1.0),
)


ScreenSteps = create_model(
    "ScreenSteps",
    __base__=Table,
    __doc__="[sweep] screen_steps: the spacing of the screen of a region box, per axis: a multiple of the box's "
    "step (the screen takes the box's values at that spacing from lower, and upper).  Default: 4 steps of TTT, 2 "
    "of TK, 2 of the speed and 3 of FL.",
    ttt_min=(number("min", "TTT spacing", gt=0.0, le=720.0) | None, None),
    tk_deg=(number("deg", "TK spacing", gt=0.0, le=360.0) | None, None),
    mach=(number("-", "Mach spacing", gt=0.0, le=1.0) | None, None),
    tas_kt=(number("kt", "TAS spacing", gt=0.0, le=700.0) | None, None),
    cas_kt=(number("kt", "CAS spacing", gt=0.0, le=500.0) | None, None),
    fl=(number("FL", "FL spacing", gt=0.0, le=500.0) | None, None),
)


class Sweep(Table):
    """[sweep]: the search of ``mh370nlp sweep``: the pipeline (the default), the multistart's start grid, and how
    optima are grouped."""

    threshold_km: number("km", "epsilon of a consistent solution", gt=0.0, le=20000.0) = 25.0
    timeout_s: number("s", "a task (a solve, a batch of trajectories) that takes longer is retried, then marked "
                      "failed", gt=0.0, le=604800.0) = 300.0  # fmt: skip
    retries: integer("retries of a task that timed out or whose worker died", ge=0, le=100) = 1
    region: list[str] | None = Field(
        None, min_length=1, description="[search] boxes whose consistent region the pipeline finds (default: all)"
    )
    screen_steps: ScreenSteps = Field(default_factory=ScreenSteps)
    screen_step_s: number("s", "the screen's RK4 step once the turn is flown (before it: solver.max_step_s)",
                          ge=1.0, le=3600.0) = 300.0  # fmt: skip
    basin_km: number("km", "a basin: screen points with epsilon <= this, connected", gt=0.0, le=20000.0) = 150.0
    density_bin_deg: number("deg", "latitude bins of the density along the 7th arc", gt=0.0, le=10.0) = 0.1
    density_tol_deg: number("deg", "the density is refined until its median moves less than this", gt=0.0,
                            le=10.0) = 0.05  # fmt: skip
    screen: dict[str, Box] = Field(
        default_factory=dict, description="boxes [sweep.screen.NAME] the pipeline screens on their own grid for "
        "basins outside the region boxes (no region is refined in them)"
    )  # fmt: skip
    boxes: list[str] | None = Field(None, min_length=1, description="start boxes of --method nlp (default: all)")
    cluster_tol: ClusterTol = Field(default_factory=ClusterTol)
    bounds: SweepBounds = Field(default_factory=SweepBounds)
    starts: dict[str, Box] = Field(
        default_factory=dict, description="start boxes [sweep.starts.NAME] of --method nlp (default: the [search] "
        "boxes)"
    )  # fmt: skip


class Solver(Table):
    """[solver]: the transcription and IPOPT."""

    hessian: Literal["gauss-newton", "limited-memory", "exact"] = Field(
        DEFAULT_HESSIAN, description="Gauss-Newton on the residuals, L-BFGS, or the exact Hessian"
    )
    max_iter: integer("IPOPT iterations at most", ge=1, le=100_000) = 200
    tol: number("-", "IPOPT convergence tolerance", gt=0.0, le=0.1) = 1e-8
    mu_strategy: Literal["adaptive", "monotone"] = Field(
        "adaptive", description="IPOPT's barrier update: adaptive (fewer iterations, docs/performance.md) or "
        "monotone (IPOPT's own default)"
    )  # fmt: skip
    mu_oracle: Literal["quality-function", "loqo", "probing"] = Field(
        "quality-function", description="the adaptive barrier's oracle (IPOPT's mu_oracle); the sweep's pipeline "
        "uses loqo for its polishes and the quality function for its FL profile"
    )  # fmt: skip
    max_step_s: number("s", "RK4 step at most", ge=0.1, le=10.0) = 10.0
    steps_per_interval: integer("RK4 steps per shooting interval", ge=1, le=200) = 20


class Weather(Table):
    """[weather]: the wind and temperature grid."""

    path: str = Field("", description="NetCDF/GRIB grid, relative to this file (used without --weather)")
    method: Literal["linear", "smooth"] = Field("linear", description="linear, or a C2 cubic B-spline")
    out_of_domain: Literal["raise", "clamp"] = Field("raise", description="outside the grid: fail, or clamp")


class Satellite(Table):
    """[satellite]: the ephemeris and the channel biases."""

    ephemeris: Literal[EPHEMERIDES] = Field("table4", description="Ashton Table 4 (cubic Hermite) or Tas's poly")
    bto_bias_us: number("us", "BTO bias (Ashton Table 3 mean)", ge=-1e6, le=0.0) = BTO_BIAS_US
    bfo_bias_hz: number("Hz", "BFO bias (Ashton Table 5); the prior when estimated", ge=-1000.0, le=1000.0) = (
        BFO_BIAS_HZ
    )
    bfo_bias_sigma_hz: number("Hz", "sigma of the BFO bias prior", gt=0.0, le=1000.0) = 25.0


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
                raise fault(f"{spacing:g} is not a multiple of the step {a.step:g} of "
                            f"search.{box}.{k}", f"sweep.screen_steps.{k}")  # fmt: skip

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
            raise fault(f"the glide ends at {format_clock(t_end)} UTC, past the {eph.name} ephemeris "
                        f"({format_clock(eph.t_max_s)})", "glide.duration_min")  # fmt: skip

    def _check_modes(self) -> None:
        g = self.glide
        if (g.cd0 is None) != (g.k2 is None):
            raise fault("give the glide's drag polar whole: both cd0 and k2, or neither",
                        "glide.k2" if g.k2 is None else "glide.cd0")  # fmt: skip
        c, par = self.cruise, self.parameters
        if c.waypoint is not None and c.navigation != "great-circle":
            raise fault(f'a waypoint needs navigation = "great-circle", not {c.navigation!r}', "cruise.waypoint")
        for k in ("wp_lat_deg", "wp_lon_deg"):
            if getattr(par, k) is not None and c.waypoint is None:
                raise fault("a free waypoint needs cruise.waypoint (its start)", f"parameters.{k}")
        key2 = SPEED2_KEYS[c.speed]
        for k in SPEED2_KEYS.values():
            if getattr(par, k) is not None and (k != key2 or not c.speed_change):
                raise fault(f"only with cruise.speed_change = true and cruise.speed = {c.speed!r} ({key2})",
                            f"parameters.{k}")  # fmt: skip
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
