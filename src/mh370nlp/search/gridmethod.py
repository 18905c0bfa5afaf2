"""The grid method behind ``mh370nlp sweep --method grid``: the consistent solutions of the vectorised grid search
(:func:`mh370nlp.search.grid.grid_search`) over each search box, written like a sweep's (summary and tables)."""

from __future__ import annotations

import inspect
from collections.abc import Iterable
from pathlib import Path

from ..core.errors import Mh370Error, ProblemFileError
from ..inputs.problem import PARAMS, Problem, load_problem
from ..results.io import json_safe
from .fingerprint import open_inputs, setup_id
from .starts import check_grid_hypothesis, start_id, sweep_problem, sweep_settings
from .status import OK, SOLVER_FAILED
from .store import FolderLock
from .summary import SweepResult, build_summary, weather_info, write_outputs


def _boxes(problem: Problem, boxes: Iterable[str] | None) -> tuple[str, ...]:
    boxes = tuple(boxes) if boxes else tuple(problem.search)
    if not boxes:
        raise ProblemFileError(problem.path, "search", "no search box for --method grid (add [search.NAME])")
    for b in boxes:
        if b not in problem.search:
            raise Mh370Error(f"--box {b}: no search box {b!r} in [search] (have: {', '.join(problem.search)})")
    return boxes


def _record(problem: Problem, box: str, d: dict) -> dict:
    p = d["parameters"]
    return {
        "id": start_id(box, {k: _param(d, problem, k) for k in PARAMS}),
        "box": box,
        "status": OK if d["success"] else SOLVER_FAILED,
        "success": d["success"],
        "epsilon_km": d["epsilon_km"],
        "optimum": {
            "ttt_min": p["ttt_min"],
            "tk_deg": p["tk_deg"],
            "tk_unwrapped_deg": p["tk_unwrapped_deg"],
            problem.speed_key: p[problem.speed_key],
            "fl": p["fl"],
        },
    }


def run_grid(
    problem: Problem | str | Path,
    out_dir: str | Path,
    *,
    weather: str | Path | None = None,
    boxes: Iterable[str] | None = None,
    threshold_km: float | None = None,
    jobs: int | None = None,
) -> SweepResult:
    """The consistent solutions of ``grid_search`` over each search box (default: every ``[search]`` box),
    written like a sweep's.  ``solutions`` (and the tables) hold every consistent grid point; ``clusters`` groups
    neighbouring points (within ``cluster_tol``).  ``counts.starts`` is the number of grid points evaluated.
    ``jobs`` > 1 is passed as ``workers``."""
    try:
        from .grid import grid_search
    except ImportError as exc:
        raise Mh370Error(f"--method grid: the grid method (mh370nlp.search.grid) is not available ({exc})") from None
    if not isinstance(problem, Problem):
        problem = load_problem(problem)
    check_grid_hypothesis(problem, "the grid method")
    sw = sweep_settings(problem)
    threshold_km = float(sw.threshold_km if threshold_km is None else threshold_km)
    boxes = _boxes(problem, boxes)
    grid, inputs = open_inputs(problem, weather)
    eff = sweep_problem(problem)
    records, docs = [], {}
    n_points = 0
    for box in boxes:
        if jobs and jobs > 1 and "workers" in inspect.signature(grid_search).parameters:
            res = grid_search(eff, grid, box=box, workers=jobs)
        else:
            res = grid_search(eff, grid, box=box)
        found = res.solutions(eff, grid, threshold_km)
        try:
            n_points += len(res)
        except TypeError:  # a result without a length: count its solutions
            n_points += len(found)
        for sol in found:
            d = json_safe(sol.to_dict())
            records.append(_record(problem, box, d))
            docs[records[-1]["id"]] = d
    out = Path(out_dir)
    with FolderLock(out):
        summary = build_summary(
            problem,
            method="grid",
            weather=weather_info(grid, inputs.weather.path),
            inputs=inputs,
            boxes=boxes,
            threshold_km=threshold_km,
            records=records,
            solution_docs=docs,
            n_starts=len(records),
            setup=setup_id(problem, inputs),
            keep_all=True,
            counts_update={"starts": n_points, "done": n_points, "succeeded": n_points, "failed": 0, "pending": 0},
        )
        paths = write_outputs(out, summary)
    return SweepResult(out, summary, records, n_points, 0, False, paths, "grid")


def _param(doc: dict, problem: Problem, k: str) -> float:
    p = doc["parameters"]
    return float(p["tk_unwrapped_deg"] if k == "tk_deg" else p[problem.param_key(k)])
