"""The sections the pipeline (``mh370nlp sweep``, method ``pipeline``) adds to a sweep's summary: the consistent
region of each region box, a row per flight level, the basins of the screen, the density along the 7th arc, the
time of each stage and what left the weather grid.  Version 1.2 of the summary added them."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import ConfigDict, Field

from .base import Count, NonNegative, Section

Interval = Annotated[list[float], Field(min_length=2, max_length=2, description="[south, north], deg")]


class RegionPoint(Section):
    """A consistent point of a region box's lattice (epsilon from the NLP's integrator)."""

    kind: str = Field(description="grid: a point of the box's lattice")
    flat_index: int = Field(None, description="its index in the box's lattice (C order)")
    parameters: dict[str, float] = Field(description="ttt_min, tk_deg, the speed and fl, in their units")
    epsilon_km: float
    chi2: float = Field(None, description="sum of the squared residuals over sigma")
    lat7_deg: float = Field(None, description="the position at t7 (its 7th-arc crossing)")
    lon7_deg: float = Field(None, description="the position at t7 (its 7th-arc crossing)")
    end_lat_deg: float = Field(None, description="the end point E")
    end_lon_deg: float = Field(None, description="the end point E")
    fuel_error_extrapolated_s: float | None = Field(
        None,
        description="the fuel exhaustion time extrapolated linearly from the t7 state (fuel at t7 / burn rate at t7), "
        "minus the hypothesis's (not the exact fuel_error_s of a solution)",
    )
    fuel_error_extrapolated_pct: float | None = Field(
        None, description="fuel_error_extrapolated_s in % of the time from ACARS to t7"
    )
    fuel_error_s: float | None = Field(
        None,
        description="an NLP optimum's exact fuel error (kind optimum); in documents before 1.3 also a lattice point's "
        "extrapolated one",
    )
    fuel_error_pct: float | None = Field(None, description="fuel_error_s in % of the time from ACARS to t7")
    fuel_confirmed: bool
    left_grid: bool = Field(None, description="its trajectory was clamped to the weather grid")


class RegionBox(Section):
    """The consistent region of one region box: the flood fill around the valley of the screen."""

    box: str
    grid_points: Count = Field(None, description="points of the box's lattice")
    screen_points: Count = Field(None, description="points the screen evaluated")
    evaluated: Count = Field(None, description="points evaluated in all")
    waves: list[Count] = Field(None, description="points evaluated by each wave of the flood fill")
    closed: bool = Field(None, description="the flood fill found the region's border")
    verified: Count = Field(None, description="points evaluated with the NLP's integrator")
    consistent: int
    fuel_confirmed: Count = None
    points: list[RegionPoint]


class FlightLevelRow(Section):
    """One FL of a region box: the region's consistent points there, and the NLP optimum at that FL."""

    fl: float
    region_consistent: Count = None
    region_min_epsilon_km: float | None = None
    region_fuel_confirmed: Count = None
    nlp_status: str = Field(
        description="ok, infeasible, solver-failed, outside-weather (the statuses of a task), or not-run"
    )
    note: str | None = Field(None, description="why there is no optimum (null when there is)")
    nlp_epsilon_km: float = None
    nlp_ttt_min: float = None
    nlp_tk_deg: float = None
    nlp_speed: float | None = Field(None, description="the fitted speed, in the unit of the problem's speed key")
    nlp_fuel_error_pct: float | None = None
    nlp_fuel_confirmed: bool = None
    nlp_sigma_along_arc7_km: float | None = Field(None, description="1-sigma of the 7th-arc crossing along the arc")
    nlp_end_lat_deg: float = None
    nlp_end_lon_deg: float = None


class BasinPolish(Section):
    """The NLP polish of a basin's best point."""

    id: str = Field(description="the task's id")
    status: str | None = None
    epsilon_km: float | None = None
    optimum: dict[str, float] | None = Field(None, description="the fitted parameters, by key, in their units")
    error: str | None = None


class Basin(Section):
    """A basin of the screen: connected screen points with epsilon <= basin_km."""

    id: str = None
    box: str = Field(description="the screen box it was found in")
    status: Literal["polish", "outside-weather", "merged"]
    merged_into: str | None = Field(None, description="the region box it was screened finer in (merged)")
    best: dict[str, float] = Field(description="its best screen point, by parameter key, in their units")
    epsilon_km: float = Field(None, description="epsilon of its best point")
    min_epsilon_km: float = None
    screen_points: Count = None
    left_grid: Count = Field(None, description="its screen points whose trajectory left the weather grid")
    fuel_error_extrapolated_s: float | None = Field(
        None, description="the best point's fuel error extrapolated linearly from its t7 state"
    )
    fuel_error_s: float | None = Field(None, description="fuel_error_extrapolated_s as documents before 1.3 name it")
    ranges: dict[str, Interval] = Field(None, description="[lowest, highest] of each parameter over its points")
    polish: BasinPolish = None
    note: str = None


class DensityRound(Section):
    """One refinement of the density: the cells split, and how far the median moved."""

    round: int
    refined_cells: Count
    points: Count = Field(description="trajectories evaluated in the round")
    median_before_deg: float | None
    median_lat_deg: float | None
    shift_deg: float | None = Field(description="|median_lat_deg - median_before_deg|")


class Density(Section):
    """A probability along the 7th arc, in bins of latitude."""

    bins_lat_deg: list[float] = Field(description="bin edges along the 7th arc (latitude, deg), one more than the bins")
    probability: list[NonNegative] = Field(description="probability of each bin (sums to 1)")
    median_lat_deg: float
    interval_50_deg: Interval
    interval_90_deg: Interval
    interval_95_deg: Interval
    effective_points: float = Field(None, description="1 / sum w^2 of the normalised weights")


class FuelConfirmedDensity(Density):
    """The density of the fuel-confirmed trajectories alone."""

    probability_mass: float = Field(None, ge=0, le=1.0000001, description="their share of the probability")


class Arc7Density(Density):
    """The probability along the 7th arc of the first region box: every evaluated trajectory weighted by
    exp(-chi2/2) of its residuals over sigma and the volume of the box it stands for, uniform prior over the
    box; rounds: the refinements until the median moved less than tolerance_deg; fuel_confirmed: the same for
    the fuel-confirmed trajectories (probability_mass: their share)."""

    box: str = None
    prior: str = None
    likelihood: str = None
    latitude: str = Field(None, description="which latitude of a trajectory is binned")
    cells: Count = Field(None, description="the cells (boxes of parameter space) weighed")
    rounds: list[DensityRound] = None
    converged: bool = None
    tolerance_deg: float = None
    fuel_confirmed: FuelConfirmedDensity | None = None


class StageTimes(Section):
    """One stage of the pipeline: its tasks and the time its workers spent."""

    tasks: Count
    points: Count = Field(description="trajectories or solves")
    task_time_s: float = Field(description="summed wall time of its tasks")
    cpu_time_s: float = Field(description="summed CPU time of its tasks")


class Stages(Section):
    """The wall time of the run, and per stage (screen, polish, profile, region, exact, document, density, ...)
    its tasks and times."""

    model_config = ConfigDict(extra="allow")  # the stages, by name: each value a StageTimes
    __pydantic_extra__: dict[str, StageTimes] = Field(init=False)

    wall_time_s: float


class OutsideWeather(Section):
    """The basins of the screen whose trajectories leave the weather grid, and what to do about it."""

    basins: Count
    boxes: list[str]
    message: str
