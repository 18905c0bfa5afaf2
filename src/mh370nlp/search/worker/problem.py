"""The problem as a search solves it: ``[sweep]``'s bounds over ``[parameters]``, the FL fixed per task (what every
worker builds its solver and evaluators from, and what the setup id hashes)."""

from __future__ import annotations

from dataclasses import replace

from ...core.errors import ProblemFileError
from ...inputs.problem import Bound, Problem, SweepSettings


def sweep_settings(problem: Problem) -> SweepSettings:
    """The ``[sweep]`` settings of ``problem`` (a fault of the problem file when it has none)."""
    if problem.sweep is None:
        raise ProblemFileError(problem.path, "sweep", "no [sweep] settings")
    return problem.sweep


def sweep_problem(problem: Problem) -> Problem:
    """The problem as the sweep solves it: ``sweep.bounds`` over ``[parameters]``, FL fixed per start."""
    bounds = dict(problem.bounds)
    if problem.sweep is not None:
        bounds.update(problem.sweep.bounds)
    fl = bounds["fl"]
    bounds["fl"] = Bound(fl.lower, fl.upper, False, fl.start)
    return replace(problem, bounds=bounds)
