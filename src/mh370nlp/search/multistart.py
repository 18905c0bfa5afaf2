"""The multistart sweep: solve the NLP from every point of the start boxes, group the optima, tabulate them.

``run_sweep(problem, out_dir)`` builds the start grid (:mod:`mh370nlp.search.starts`), solves every start not
already finished in ``out_dir`` as one stage of :func:`mh370nlp.search.driver.run_stage`, and writes:

- ``runs.jsonl``: one line per finished start (streamed: append, flush, fsync), the resume record;
- ``solutions.jsonl``: the full solution document of every successful start (streamed the same way);
- ``summary.json`` and the tables (:mod:`mh370nlp.search.summary`).

The starts run in-process (``jobs=1``), in local worker processes (pebble, spawn) or on a ``dask.distributed``
cluster (:mod:`mh370nlp.search.executors`).  Workers receive the problem's path and the overrides of the problem
file, and the paths and sha256 of the weather and the handshake table, never CasADi objects; each builds its
solver once (one per setup: each start's FL is just bounds) and checks that the files it opens are the ones the
main process hashed.  The output folder is locked for the whole run.
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import fields
from pathlib import Path
from typing import Any

from ..core.errors import Mh370Error, WeatherDomainError
from ..inputs.problem import Problem, load_problem
from ..results.io import json_safe
from .clusters import cluster_runs
from .driver import Stage, StageRun, StopRun, Task, describe, run_stage
from .executors import executor_factory, is_in_process
from .fingerprint import InputFiles, open_inputs, setup_id
from .starts import Start, start_grid, sweep_problem, sweep_settings
from .status import ERROR, OK, OUTSIDE_WEATHER, SOLVER_FAILED
from .store import FolderLock, Streams
from .summary import SweepResult, build_summary, weather_info, write_outputs
from .worker import problem_for, remember_weather, solver_for, worker_name, worker_weather

RUNS_FILE = "runs.jsonl"
SOLUTIONS_FILE = "solutions.jsonl"
LEAVES_WEATHER = "trajectory leaves the weather grid"  # in a Solution's status (mh370nlp.nlp.solver)
RECORD_DEFAULTS = {
    "epsilon_km": None,
    "optimum": None,
    "iterations": None,
    "wall_time_s": None,
    "worker": None,
    "error": None,
}


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during a sweep: the finished runs are kept (and summarised); ``result`` says how far
    it got, ``signum`` which signal stopped it."""

    def __init__(self, result: SweepResult, signum: int):
        super().__init__(f"interrupted after {result.counts['done']} of {result.counts['starts']} starts")
        self.result = result
        self.signum = signum


class SweepStopped(Mh370Error):
    """A fault stopped the sweep (an input changed, the cluster went away): the finished runs are kept and
    summarised (``interrupted``); re-running resumes."""

    def __init__(self, message: str, result: SweepResult):
        super().__init__(message)
        self.result = result


def problem_overrides(problem: Problem) -> dict[str, Any]:
    """The fields in which ``problem`` differs from its file (what a worker applies after loading the file)."""
    base = load_problem(Path(problem.path).resolve())
    return {
        f.name: getattr(problem, f.name) for f in fields(Problem) if getattr(problem, f.name) != getattr(base, f.name)
    }


def record_of(sol, problem: Problem) -> dict[str, Any]:
    p = sol.parameters
    status = sol.solver.get("status")
    if sol.success:
        code = OK
    else:
        code = OUTSIDE_WEATHER if LEAVES_WEATHER in str(status) else SOLVER_FAILED
    return {
        "status": code,
        "success": bool(sol.success),
        "epsilon_km": sol.epsilon_km,
        "epsilon_no_wind_km": sol.epsilon_no_wind_km,
        "optimum": {
            "ttt_min": p["ttt_min"],
            "tk_deg": p["tk_deg"],
            "tk_unwrapped_deg": p["tk_unwrapped_deg"],
            problem.speed_key: p[problem.speed_key],
            "fl": p["fl"],
        },
        "end_point": {"lat_deg": sol.end_point["lat_deg"], "lon_deg": sol.end_point["lon_deg"]},
        "fuel_error_pct": sol.fuel.get("fuel_error_pct"),
        "iterations": sol.solver.get("iterations"),
        "ipopt_status": status,
        "solve_time_s": sol.solver.get("solve_time_s"),
        "warnings": list(sol.warnings or []),
        "error": None if sol.success else f"IPOPT {status}",
    }


def solve_start(task: dict) -> dict:
    """Solve one start (the task function of the sweep, on every executor).  Returns ``{"record": ...,
    "payload": ...}``: the run record, and the full solution document when the solve succeeded.  A fault of the
    start is a record (its status says what happened); an input file that changed raises
    :class:`~mh370nlp.search.fingerprint.InputChanged`, which stops the sweep."""
    t0 = time.perf_counter()
    record: dict[str, Any] = {"status": ERROR, "success": False, "error": None}
    payload = None
    try:
        problem = problem_for(task)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            solver = solver_for(task, problem, task["start"]["params"]["fl"])
            sol = solver.solve(dict(task["start"]["params"]))
        record.update(record_of(sol, problem))
        if sol.success:
            payload = json_safe(sol.to_dict())
    except StopRun:  # an input changed: no result of this start is true to the sweep's inputs
        raise
    except WeatherDomainError as exc:
        record.update(status=OUTSIDE_WEATHER, error=str(exc))
    except Exception as exc:  # a fault of this start must not stop the sweep
        record["error"] = describe(exc)
    record["wall_time_s"] = time.perf_counter() - t0
    record["worker"] = worker_name()
    return {"record": json_safe(record), "payload": payload}


# ------------------------------------------------------------------------------------- the sweep
def _stage(problem: Problem, starts: list[Start], base: dict, fn: Callable[[dict], dict]) -> Stage:
    sw = sweep_settings(problem)
    tasks = [
        Task(
            id=s.id,
            args={**base, "start": {"id": s.id, "box": s.box, "params": s.params}},
            fields={"box": s.box, "start": {problem.param_key(k): v for k, v in s.params.items()}},
        )
        for s in starts
    ]
    return Stage(
        name="sweep",
        tasks=tasks,
        fn=fn,
        timeout_s=float(sw.timeout_s),
        retries=int(sw.retries),
        noun="start",
        score="epsilon_km",
        record_defaults=RECORD_DEFAULTS,
    )


def _task_base(problem: Problem, inputs: InputFiles, setup: str, in_process: bool) -> dict[str, Any]:
    return {
        "problem": sweep_problem(problem) if in_process else None,  # as the workers build it
        "overrides": {} if in_process else problem_overrides(problem),
        "inputs": inputs.to_dict(),
        "setup": setup,
    }


def _summarise(problem, streams: Streams, run: StageRun, starts, grid, inputs, boxes, threshold_km, setup):
    sw = sweep_settings(problem)
    records = [run.latest[s.id] for s in starts if s.id in run.latest]
    clusters = cluster_runs(records, sw.cluster_tol, problem.speed_key)
    docs = streams.load_payloads({c.best["id"] for c in clusters})
    missing = [c for c in clusters if c.best["id"] not in docs]  # normally none: then any member will do
    if missing:
        docs.update(streams.load_payloads({m["id"] for c in missing for m in c.members}))
    summary = build_summary(
        problem,
        method="nlp",
        weather=weather_info(grid, inputs.weather.path),
        inputs=inputs,
        boxes=boxes,
        threshold_km=threshold_km,
        records=records,
        solution_docs=docs,
        n_starts=len(starts),
        setup=setup,
        interrupted=run.interrupted,
    )
    return summary, records


def run_sweep(
    problem: Problem | str | Path,
    out_dir: str | Path,
    *,
    weather: str | Path | None = None,
    jobs: int | None = None,
    dask: Any = None,
    boxes: Iterable[str] | None = None,
    threshold_km: float | None = None,
    retry_failed: bool = False,
    quiet: bool = False,
    progress: bool | None = None,
    mp_context: str = "spawn",
    log: Callable[[str], None] | None = None,
    task: Callable[[dict], dict] = solve_start,
) -> SweepResult:
    """Run the multistart sweep of ``problem`` into ``out_dir`` (see the module doc).

    ``jobs``: local worker processes (default ``os.cpu_count()``; 1 runs in this process).  ``dask``: a
    scheduler address or a ``distributed.Client`` (then ``jobs`` is ignored).  ``boxes``: start boxes (default
    ``sweep.boxes``).  Starts already in ``out_dir/runs.jsonl`` are skipped, except transient failures (timeout,
    worker-died); ``retry_failed`` re-runs the permanent ones too.  ``progress``: a tqdm bar on stderr (default:
    when stderr is a terminal and not quiet).  ``task``: the task function (a picklable module-level function of
    a task dict; default :func:`solve_start`).  Ctrl-C and SIGTERM raise :class:`SweepInterrupted`, a fault that
    stops the run :class:`SweepStopped`, both after keeping and summarising what finished."""
    if not isinstance(problem, Problem):
        problem = load_problem(problem)
    sw = sweep_settings(problem)
    threshold_km = float(sw.threshold_km if threshold_km is None else threshold_km)
    boxes = tuple(boxes) if boxes else sw.boxes
    grid, inputs = open_inputs(problem, weather)
    starts = start_grid(problem, boxes)
    setup = setup_id(problem, inputs)
    out = Path(out_dir)
    in_process = is_in_process(jobs, dask)
    if in_process:
        remember_weather(grid)
    show = (not quiet) and (sys.stderr.isatty() if progress is None else progress)
    quiet_log = (lambda msg: None) if quiet and log is None else log
    with FolderLock(out), worker_weather(grid) as worker_setup:
        streams = Streams(out, setup, records=RUNS_FILE, payloads=SOLUTIONS_FILE, payload_key="solution")
        stage = _stage(problem, starts, _task_base(problem, inputs, setup, in_process), task)
        make = executor_factory(jobs, dask, len(starts), mp_context, worker_setup=worker_setup)
        run = run_stage(stage, streams, make, retry_failed=retry_failed, show_progress=show, log=quiet_log)
        summary, records = _summarise(problem, streams, run, starts, grid, inputs, boxes, threshold_km, setup)
        paths = write_outputs(out, summary)
    result = SweepResult(out, summary, records, run.ran, run.skipped, run.interrupted, paths, run.backend)
    if run.stopped is not None:
        c = result.counts
        raise SweepStopped(f"{run.stopped}; {c['done']} of {c['starts']} starts done and kept in {out}", result)
    if run.signum is not None:
        raise SweepInterrupted(result, run.signum)
    return result
