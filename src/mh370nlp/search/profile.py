"""The NLP stages of the pipeline: the polish of a basin's best point and the flight-level profile, each solve a
task and the document of its optimum another.

The profile is the optimum at every FL of a region box's FL axis, the FL held fixed (only bounds: one solver per
worker).  It starts at the FL of the polished basin and walks up and down the axis, starting each FL from its
neighbour's optimum (or, when that FL had none, from the nearest optimum below it in the walk), moved on by the
change of the optimum over the walk's last step when there is one (a secant predictor); a solve that fails is
run once more from the best evaluated grid point at its FL.  With a hard fuel constraint at a fixed time every
start's speed is first moved onto the constraint (:meth:`Solver.fuel_start
<mh370nlp.nlp.solver.Solver.fuel_start>`).

With a hard fuel constraint an FL at which no speed within the NLP's bounds can burn the fuel exactly by t7 has
no feasible point: before IPOPT is run, :meth:`Solver.fuel_fault <mh370nlp.nlp.solver.Solver.fuel_fault>` looks
at the fuel at t7 of the start's TTT and TK at speeds across the bounds; when it has one sign at all of them the FL
is recorded ``infeasible`` (and so is an FL at which IPOPT itself finds the problem infeasible).
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from ..core.errors import WeatherDomainError
from ..results.io import json_safe
from .driver import StopRun, describe
from .status import ERROR, INFEASIBLE, OK, OUTSIDE_WEATHER, SOLVER_FAILED
from .worker import problem_for, solver_for, worker_name

IPOPT_INFEASIBLE = ("Infeasible_Problem_Detected", "Restoration_Failed")
# IPOPT's barrier oracle per NLP stage (None: the problem's; the pipeline's is loqo, search/pipeline.py).  From a
# neighbour's optimum the quality function took 43 iterations over pleter2016's 9 FL steps where loqo took 71; from
# a basin's coarse best point loqo took 5 where it took 26 (a second IPOPT instance per worker: about 0.3 s).
STAGE_MU_ORACLE = {"polish": None, "profile": "quality-function"}
_ARRAYS = ("params", "nodes_x", "tail_x", "descent_x")  # the NlpResult fields that are arrays


def _nlp_result_dict(res) -> dict:
    return {
        "success": bool(res.success),
        "status": res.status,
        "iterations": int(res.iterations),
        "wall_time_s": float(res.wall_time_s),
        "objective": float(res.objective),
        "t_ex_s": float(res.t_ex_s),
        **{k: np.asarray(getattr(res, k), dtype=float).tolist() for k in _ARRAYS},
        "start": {k: float(v) for k, v in res.start.items()},
        "bfo_bias_hz": float(res.bfo_bias_hz),
    }


def solve_task(task: dict) -> dict:
    """A polish or a profile step: IPOPT from the start, at the start's FL (the document of the optimum is
    :func:`document_task`, so that the next FL's solve need not wait for it).  A hard fuel constraint that
    cannot be met at the FL is ``infeasible`` without IPOPT; so is an FL at which IPOPT finds it infeasible."""
    t0 = time.perf_counter()
    rec: dict = {"status": ERROR, "success": False, "error": None}
    payload = None
    try:
        problem = problem_for(task)
        params = dict(task["start"]["params"])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            solver = solver_for(task, problem, params["fl"])
            solver.hold_fixed(params)  # the start's FL: only bounds, the same graph and IPOPT instance
            why = solver.fuel_fault(params)
            if why is None:
                res = solver.nlp.solve(
                    {k: v for k, v in solver.fuel_start(params).items() if k in solver.model.param_names},
                    mu_oracle=task.get("mu_oracle"),
                )
        if why is not None:
            rec.update(status=INFEASIBLE, error=why)
        else:
            named = solver.model.named([float(v) for v in res.params])
            optimum = {problem.param_key(k): v for k, v in named.items()}
            optimum.update(tk_deg=named["tk_deg"] % 360.0, tk_unwrapped_deg=named["tk_deg"])
            status = OK if res.success else (INFEASIBLE if res.status in IPOPT_INFEASIBLE else SOLVER_FAILED)
            rec.update(
                status=status,
                success=bool(res.success),
                optimum=optimum,
                objective=float(res.objective),
                ipopt_status=res.status,
                iterations=int(res.iterations),
                solve_time_s=float(res.wall_time_s),
                error=None if res.success else f"IPOPT {res.status}",
            )
            payload = {"nlp": _nlp_result_dict(res)}
    except StopRun:
        raise
    except Exception as exc:  # a fault of this solve must not stop the run
        rec["error"] = describe(exc)
    rec["wall_time_s"] = time.perf_counter() - t0
    rec["worker"] = worker_name()
    return {"record": json_safe(rec), "payload": payload}


def document_task(task: dict) -> dict:
    """The solution document of a solve's result (every section, the uncertainty of an optimum included)."""
    from ..nlp.transcription import NlpResult
    from .multistart import record_of

    t0 = time.perf_counter()
    rec: dict = {"status": ERROR, "success": False, "error": None}
    payload = None
    try:
        problem = problem_for(task)
        r = dict(task["result"])
        res = NlpResult(**{**r, **{k: np.asarray(r[k], dtype=float) for k in _ARRAYS}})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            solver = solver_for(task, problem, res.params[3])
            solver.hold_fixed(solver.model.named(list(res.params)))
            sol = solver.solution(res)
        rec.update(record_of(sol, problem))
        if rec["status"] == SOLVER_FAILED and any(s in str(rec.get("ipopt_status")) for s in IPOPT_INFEASIBLE):
            rec["status"] = INFEASIBLE
        if sol.success:
            payload = json_safe(sol.to_dict())
    except StopRun:
        raise
    except WeatherDomainError as exc:
        rec.update(status=OUTSIDE_WEATHER, error=str(exc))
    except Exception as exc:
        rec["error"] = describe(exc)
    rec["wall_time_s"] = time.perf_counter() - t0
    rec["worker"] = worker_name()
    return {"record": json_safe(rec), "payload": payload}


def prepare_task(task: dict) -> dict:
    """Build what the NLP stages need in this worker before they need it: the solver, its IPOPT instances, the
    functions of a solution document and of the covariance (a forward evaluation builds them)."""
    from ..nlp.covariance import sensitivity_function

    t0 = time.perf_counter()
    rec = {"status": OK, "success": True, "worker": worker_name()}
    try:
        problem = problem_for(task)
        start = dict(task["start"]["params"])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            solver = solver_for(task, problem, start["fl"])
            for oracle in STAGE_MU_ORACLE.values():
                solver.nlp.ipopt(oracle)
            sensitivity_function(solver.nlp)
            solver.evaluate([start[k] for k in solver.model.param_names])
    except Exception as exc:  # a worker that cannot prepare still runs its tasks (and reports their faults)
        rec.update(status=ERROR, success=False, error=describe(exc))
    rec["wall_time_s"] = time.perf_counter() - t0
    return {"record": rec, "payload": None}


def walk(axis: np.ndarray, f0: float) -> tuple[list[float], list[float]]:
    """The FLs of ``axis`` above and below ``f0``, nearest first."""
    axis = np.asarray(axis, dtype=float)
    up = [float(v) for v in axis if v > f0 + 1e-9]
    down = [float(v) for v in axis[::-1] if v < f0 - 1e-9]
    return up, down
