"""The sweep summary (``summary.json`` of ``mh370nlp sweep``): the pipeline, the multistart NLP or the
exhaustive method.

Versions: 1.0; 1.1 adds ``inputs`` (required from 1.1 on), the outside-weather status and
``counts.outside_weather``; 1.2 adds the method pipeline and its sections (:mod:`.pipeline`); 1.3 names the
complete search ``exhaustive`` (``grid`` before) and a lattice point's or a basin's fuel error extrapolated from t7
``fuel_error_extrapolated_s`` (``fuel_error_s`` before).  Every method writes 1.3; older documents still read.
"""

from __future__ import annotations

from typing import Annotated, Literal, get_args

from pydantic import Field, model_validator

from .base import Count, Document, NonNegative, Section, Sha256, UtcTime
from .pipeline import Arc7Density, Basin, FlightLevelRow, OutsideWeather, RegionBox, Stages
from .solution import SPEED_ONE_OF, SolutionDocument, WeatherRef, _one_speed

Method = Literal["pipeline", "nlp", "exhaustive", "grid"]
METHODS = get_args(Method)


class ProblemId(Section):
    """The problem file of the sweep."""

    name: str
    path: str
    sha256: Sha256


class FileRef(Section):
    """An input file by path and content."""

    path: str
    sha256: Sha256


class Inputs(Section):
    """The files the solves read, by path and content: the problem file, the weather file and the handshake
    table (observations.handshakes, or the packaged table); the setup id covers their sha256."""

    problem: FileRef
    weather: FileRef
    handshakes: FileRef


class Bound(Section):
    """A parameter's bounds in the sweep (in its unit)."""

    lower: float = Field(description="in the parameter's unit")
    upper: float = Field(description="in the parameter's unit")
    free: bool = None


class Counts(Section):
    """How many starts (or grid points) there were, and what became of them."""

    starts: Count = Field(description="nlp: starts of the selected boxes; exhaustive: grid points evaluated")
    done: Count = Field(description="starts with a final record (this run's and earlier ones)")
    succeeded: Count = None
    failed: Count = Field(
        description="done but not converged: solver-failed, outside-weather, infeasible, error, timeout, worker-died"
    )
    outside_weather: Count = Field(
        None, description="failed because the solved trajectory leaves the weather grid (status outside-weather)"
    )
    pending: Count = None
    clusters: Count
    consistent: Count = Field(
        description="entries of solutions with epsilon_km <= threshold_km (pipeline: consistent region points)"
    )
    fuel_confirmed: Count = Field(None, description="pipeline: consistent region points that are fuel-confirmed")
    evaluated: Count = Field(None, description="pipeline: trajectories evaluated by the screen, region and density")
    solves: Count = Field(None, description="pipeline: NLP solves")


class ClusterParameters(Section):
    """The optimum's parameters (the cluster's mean)."""

    model_config = {"json_schema_extra": SPEED_ONE_OF}

    ttt_min: float
    tk_deg: float
    tk_unwrapped_deg: float = None
    mach: float = None
    tas_kt: float = None
    cas_kt: float = None
    fl: float

    @model_validator(mode="after")
    def _speed(self):
        _one_speed(self.__dict__, "clusters[].parameters")
        return self


class LatLon(Section):
    lat_deg: float
    lon_deg: float


class Cluster(Section):
    """A distinct optimum: solutions[solution_index], and the runs (grid points) that reached it."""

    index: Count
    solution_index: Count
    count: int = Field(ge=1, description="runs that reached this optimum")
    epsilon_km: float
    consistent: bool
    best_start_id: str = None
    box: str | None = None
    parameters: ClusterParameters
    end_point: LatLon = None
    start_ids: list[str] = None


class Arc7Line(Section):
    """The 7th arc the spread is measured from."""

    time_utc: UtcTime
    bto_us: float
    h_m: float = Field(description="the height the arc is drawn at")
    ephemeris: str
    bto_bias_us: float


class EndpointSpread(Section):
    """The end points E of the consistent solutions along the 7th arc; the polygon is in endpoints.geojson."""

    count: int = Field(ge=1)
    lat_min_deg: float = Field(ge=-90, le=90)
    lat_max_deg: float = Field(ge=-90, le=90)
    lon_min_deg: float = Field(ge=-180, le=180)
    lon_max_deg: float = Field(ge=-180, le=180)
    max_arc_distance_km: NonNegative = Field(description="the largest distance of an end point from the arc")
    offset_km: float = Field(None, description="the polygon's half-width about the arc")
    lat_margin_deg: float = Field(None, description="the polygon's margin beyond the points, along the arc")
    arc7: Arc7Line = None


class SweepSummary(Document):
    """The outcome of mh370nlp sweep: the pipeline (method pipeline, the default), the multistart sweep (method
    nlp) or the exhaustive method (method exhaustive; grid in the documents written before the name changed).
    solutions: full solution documents, exactly as mh370nlp solve writes them, sorted by epsilon_km: for nlp
    the best run of each cluster (the distinct optima: optima that agree within cluster_tol in every
    parameter), for exhaustive every consistent lattice point, for the pipeline its NLP optima (the polish of each
    basin and the FL profile). clusters[i] describes the optimum solutions[clusters[i].solution_index] and
    counts the runs (lattice points) that reached it. Units are in the names. Version 1.1 adds inputs (the path
    and sha256 of every input file), the outside-weather status and counts.outside_weather; 1.2 adds the method
    pipeline and its sections stages, basins, region (the consistent lattice points), flight_levels (a row per FL
    of each region box), arc7_density and outside_weather; 1.3 names the complete search exhaustive (grid
    before) and a lattice point's fuel error extrapolated from its t7 state fuel_error_extrapolated_s
    (fuel_error_s before). Older documents stay valid."""

    TITLE = "mh370nlp sweep summary"
    SCHEMA_FILE = "summary.schema.json"
    model_config = {
        "json_schema_extra": {
            "allOf": [
                {
                    "if": {
                        "properties": {"schema_version": {"enum": ["1.1", "1.2", "1.3"]}},
                        "required": ["schema_version"],
                    },
                    "then": {"required": ["inputs"]},
                }
            ]
        }
    }

    schema_version: Literal["1.0", "1.1", "1.2", "1.3"] = "1.3"
    kind: Literal["mh370nlp.sweep"] = "mh370nlp.sweep"
    created_utc: UtcTime = None
    software: dict[str, str] = Field(None, description="the package's name and version")
    problem: ProblemId
    weather: WeatherRef
    inputs: Inputs = None
    method: Method = Field(description="pipeline, nlp, or exhaustive (grid: its name in documents written before)")
    setup: str = Field(
        None,
        description="hash of everything that changes a solve: the model, the bounds, the options and the content "
        "(sha256) of every input file",
    )
    boxes: list[str] = None
    threshold_km: NonNegative = Field(description="a solution is consistent when epsilon_km <= threshold_km")
    cluster_tol: dict[str, Annotated[float, Field(gt=0)]] = Field(
        None, description="optima this close in every parameter are one (by parameter key, in its unit)"
    )
    bounds: dict[str, Bound] = None
    counts: Counts
    status_counts: dict[str, Count] = Field(
        None,
        description="runs per status: ok; solver-failed, outside-weather, infeasible, error (permanent: re-run "
        "with --retry-failed); timeout, worker-died (transient: a re-run re-runs them)",
    )
    interrupted: bool = Field(
        None,
        description="the run stopped before every start was done (Ctrl-C, SIGTERM, an input that changed, a lost "
        "cluster): a re-run resumes",
    )
    solutions: list[SolutionDocument]
    clusters: list[Cluster]
    endpoint_spread: EndpointSpread | None = Field(description="null when no solution is consistent")
    region: list[RegionBox] = Field(
        None,
        description="per region box: the consistent grid points (points), how many grid points were evaluated, "
        "the flood fill's waves",
    )
    flight_levels: dict[str, list[FlightLevelRow]] = Field(
        None,
        description="per region box, a row per FL of its axis: the region's consistent points there and the NLP "
        "optimum at that FL",
    )
    basins: list[Basin] = None
    arc7_density: Arc7Density | None = None
    stages: Stages = None
    outside_weather: OutsideWeather | None = None

    @model_validator(mode="after")
    def _inputs_from_1_1(self):
        if self.schema_version != "1.0" and "inputs" not in self.model_fields_set:
            raise ValueError(f"inputs: required from schema_version 1.1 on (this is {self.schema_version})")
        return self
