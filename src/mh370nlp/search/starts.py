"""The start grid of the multistart sweep: the starts of the selected boxes of ``[sweep.starts]``, their stable ids,
and the problem as the sweep solves it."""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Iterable
from dataclasses import dataclass, replace

from ..core.errors import Mh370Error, ProblemFileError
from ..inputs.problem import PARAMS, Bound, Problem, SweepSettings


@dataclass(frozen=True)
class Start:
    """One start of the sweep: its stable id, its box and the start values (internal names)."""

    id: str
    box: str
    params: dict[str, float]


def start_id(box: str, params: dict[str, float]) -> str:
    """A stable id of a start: a hash of the box name and the start values (so re-runs can skip it)."""
    key = json.dumps({"box": box, "params": {k: round(float(params[k]), 9) for k in PARAMS}}, sort_keys=True)
    return hashlib.sha256(key.encode()).hexdigest()[:16]


def sweep_settings(problem: Problem) -> SweepSettings:
    """The ``[sweep]`` settings of ``problem`` (a fault of the problem file when it has none)."""
    if problem.sweep is None:
        raise ProblemFileError(problem.path, "sweep", "no [sweep] settings")
    return problem.sweep


def check_grid_hypothesis(problem: Problem, what: str) -> None:
    """The vectorised forward model flies (TTT, TK, speed, FL) to fuel exhaustion at t7: a one-line error for a
    hypothesis with more parameters (a speed change, a waypoint) or another exhaustion time."""
    extra = [problem.param_key(k) for k in problem.param_names if k not in PARAMS]
    if not extra and problem.exhaustion == "t7":
        return
    why = f"the parameters {', '.join(extra)}" if extra else f"fuel exhaustion {problem.exhaustion!r}"
    raise Mh370Error(
        f"{problem.path}: {what} flies TTT, TK, the speed and FL to fuel exhaustion at t7, not {why}: "
        "use --method nlp (the multistart NLP from [sweep.starts]) or mh370nlp compare"
    )


def sweep_problem(problem: Problem) -> Problem:
    """The problem as the sweep solves it: ``sweep.bounds`` over ``[parameters]``, FL fixed per start."""
    bounds = dict(problem.bounds)
    if problem.sweep is not None:
        bounds.update(problem.sweep.bounds)
    fl = bounds["fl"]
    bounds["fl"] = Bound(fl.lower, fl.upper, False, fl.start)
    return replace(problem, bounds=bounds)


def start_grid(problem: Problem, boxes: Iterable[str] | None = None) -> list[Start]:
    """The starts of the selected boxes (default ``sweep.boxes``), grouped by flight level.

    A parameter without an axis in a box starts at its default (FL: the problem's ``cruise.fl``).  A start
    outside the sweep bounds is a fault of the problem file."""
    sw = sweep_settings(problem)
    boxes = tuple(boxes) if boxes else sw.boxes
    eff = sweep_problem(problem)
    default = eff.default_start()
    out: list[Start] = []
    for box in boxes:
        if box not in sw.starts:
            raise Mh370Error(f"--box {box}: no start box {box!r} in [sweep.starts] (have: {', '.join(sw.starts)})")
        axes = sw.starts[box]
        names = [k for k in PARAMS if k in axes]
        for combo in itertools.product(*(axes[k].values() for k in names)):
            params = dict(default)
            params.update({k: float(v) for k, v in zip(names, combo, strict=True)})
            _check_in_bounds(problem, eff, box, names, params)
            out.append(Start(start_id(box, params), box, params))
    seen: set[str] = set()
    unique = [s for s in out if not (s.id in seen or seen.add(s.id))]
    return sorted(unique, key=lambda s: s.params["fl"])  # stable: box order within a flight level


def _check_in_bounds(problem: Problem, eff: Problem, box: str, names: list[str], params: dict[str, float]) -> None:
    for k in names:
        b = eff.bounds[k]
        if not b.lower - 1e-9 <= params[k] <= b.upper + 1e-9:
            raise ProblemFileError(
                problem.path,
                f"sweep.starts.{box}.{problem.param_key(k)}",
                f"{params[k]:g} outside the sweep bounds [{b.lower:g}, {b.upper:g}]",
            )
