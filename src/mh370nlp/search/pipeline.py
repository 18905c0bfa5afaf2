"""The pipeline: the default search of ``mh370nlp sweep``, in one command.

1. **Screen.**  The forward model, vectorised, on a coarse subgrid of every region box (``sweep.region``: its
   values at the spacing ``sweep.screen_steps``) and on the whole grid of every ``[sweep.screen]`` box, with the
   screen's integrator (:mod:`mh370nlp.search.screen`).
2. **Basins** (:mod:`mh370nlp.search.basins`): connected low-epsilon screen points; a basin that leaves the
   weather grid is ``outside-weather``, one a region box covers is merged into it.  No NLP yet.
3. **Polish**: the NLP from each remaining basin's best point, once.
4. **FL profile** (:mod:`mh370nlp.search.profile`): the optimum at every FL of the region box, each FL started
   from its neighbour's optimum.
5. **Region** (:mod:`mh370nlp.search.region`): every grid point of the region box with epsilon <= threshold, by
   prediction from the screen and a flood fill to closure, verified with the NLP's integrator.
6. **Density** (:mod:`mh370nlp.search.density`): the probability along the 7th arc, refined until its median
   settles.

The screen and the region use epsilon alone (as the optimal-search paper's search) and report each point's
fuel error; the NLP stages use the problem's fuel setting.  Every stage is tasks of one
:class:`~mh370nlp.search.driver.Stage` whose ``follow`` (:class:`mh370nlp.search.flow.Flow`) adds the next
tasks as results come in: on the executor of ``-j N`` (pebble worker processes) or ``--dask``, or in this
process (``-j 1``); streamed to ``runs.jsonl`` (records) and ``results.jsonl`` (payloads), so that a re-run
resumes, and Ctrl-C or SIGTERM keep what finished.  Outputs: :mod:`mh370nlp.search.pipetables`.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from ..core.errors import Mh370Error
from ..inputs.problem import Problem, load_problem
from .boxgrid import BoxGrid
from .driver import Stage, run_stage
from .executors import executor_factory, is_in_process
from .fingerprint import open_inputs, setup_id
from .flow import Flow
from .multistart import SweepInterrupted, SweepStopped, problem_overrides
from .screen import integrator_spec
from .starts import check_grid_hypothesis, sweep_problem, sweep_settings
from .store import FolderLock, Streams
from .summary import SweepResult
from .worker import remember_weather, worker_weather

# The pipeline's NLP starts near an optimum (a basin's best point, a neighbour's optimum); the solves that
# converge take 7-40 iterations.  One that has not converged by this many is given up (and the FL profile runs
# it once more from the best grid point at its FL) instead of running [solver] max_iter (200).
PIPELINE_MAX_ITER = 60
# The barrier oracle of its polishes: from a basin's coarse best point (discovery box, pleter2016) loqo took 5-7
# iterations where the quality function took 26-27 (the FL profile, from neighbours' optima, uses the quality
# function: search/profile.py STAGE_MU_ORACLE).  And its stop: the first iterate within IPOPT's acceptable_tol
# (1e-3, the constraints met to 1e-6) ends a solve.  On pleter2016's 11 pipeline solves (loqo throughout) that
# took 82 iterations instead of 106; the optima moved by 3e-4 min of TTT, 1e-4 deg of TK and 5e-9 of Mach at most
# (docs/performance.md).
PIPELINE_IPOPT = {"mu_oracle": "loqo", "acceptable_iter": 1}
RUNS_FILE = "runs.jsonl"
RESULTS_FILE = "results.jsonl"
RECORD_DEFAULTS = {"epsilon_km": None, "wall_time_s": None, "worker": None, "error": None}


def run_task(task: dict) -> dict:
    """The task function of the pipeline (every executor): an evaluation, a solve or a preparation."""
    from . import profile, screen

    fn = {
        "evaluate": screen.evaluate_task,
        "exact": screen.exact_task,
        "solve": profile.solve_task,
        "document": profile.document_task,
        "prepare": profile.prepare_task,
    }.get(task["kind"])
    if fn is None:
        raise ValueError(f"unknown task kind {task['kind']!r}")
    t = time.process_time()
    out = fn(task)
    out["record"]["cpu_time_s"] = time.process_time() - t
    return out


def box_grids(problem: Problem, region: Iterable[str]) -> dict[str, BoxGrid]:
    """The grids of the region boxes and of the ``[sweep.screen]`` boxes (region boxes first)."""
    sw = sweep_settings(problem)
    out = {}
    for b in region:
        if b not in problem.search:
            have = ", ".join(problem.search) or "none"
            raise Mh370Error(f"--box {b}: no search box {b!r} in [search] (have: {have})")
        axes = {("speed" if k == problem.speed_key else k): a for k, a in problem.search[b].items()}
        out[b] = _grid(f"search.{b}", axes, problem.fl)
    for b, axes in sw.screen.items():
        out[b] = _grid(f"sweep.screen.{b}", axes, problem.fl)
    if not out:
        raise Mh370Error(f"{problem.path}: nothing to search: no [search] box and no [sweep.screen] box")
    return out


def _grid(where: str, axes, fl: float) -> BoxGrid:
    try:
        return BoxGrid.from_axes(where.split(".")[-1], axes, fl)
    except ValueError as exc:
        raise Mh370Error(f"[{where}]: {exc}") from None


def screen_spec(problem: Problem, grids: dict[str, BoxGrid]) -> dict[str, dict[str, float]]:
    """The screen integrator of each box: fine until the box's latest turn is flown (a wide box's long turns
    do not make a narrow box's evaluations take its fine steps too)."""
    step = sweep_settings(problem).screen_step_s
    return {
        b: integrator_spec(problem, float(g.axes["ttt_min"].max()), g.axes["tk_deg"], step) for b, g in grids.items()
    }


def run_pipeline(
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
    task: Callable[[dict], dict] = run_task,
) -> SweepResult:
    """Run the pipeline of ``problem`` into ``out_dir`` (see the module doc).

    ``boxes``: the region boxes (default ``sweep.region``); ``jobs``, ``dask``, ``retry_failed``, ``progress``,
    ``task`` as for :func:`mh370nlp.search.multistart.run_sweep`.  Ctrl-C and SIGTERM raise
    :class:`~mh370nlp.search.multistart.SweepInterrupted`, a fault that stops the run
    :class:`~mh370nlp.search.multistart.SweepStopped`, both after writing what finished."""
    from dataclasses import replace

    from .pipetables import write_pipeline_outputs

    t_start = time.perf_counter()
    if not isinstance(problem, Problem):
        problem = load_problem(problem)
    check_grid_hypothesis(problem, "the pipeline's screen")
    sw = sweep_settings(problem)
    if threshold_km is not None:
        problem = replace(problem, sweep=replace(sw, threshold_km=float(threshold_km)))
        sw = problem.sweep
    problem = replace(
        problem,
        solver={
            **problem.solver,
            **PIPELINE_IPOPT,
            "max_iter": min(int(problem.solver["max_iter"]), PIPELINE_MAX_ITER),
        },
    )
    region = tuple(boxes) if boxes else sw.region
    grids = box_grids(problem, region)
    grid_w, inputs = open_inputs(problem, weather)
    setup = setup_id(problem, inputs)
    in_process = is_in_process(jobs, dask)
    if in_process:
        remember_weather(grid_w)
    eff = sweep_problem(problem)
    base = {
        "problem": eff if in_process else None,
        "overrides": {} if in_process else problem_overrides(problem),
        "inputs": inputs.to_dict(),
        "setup": setup,
    }
    n_jobs = 1 if in_process else (jobs or 2)
    flow = Flow(eff, base, list(region), grids, screen_spec(eff, grids), n_jobs)
    stage = Stage(
        name="pipeline",
        tasks=flow.initial_tasks(),
        fn=task,
        timeout_s=float(sw.timeout_s),
        retries=int(sw.retries),
        noun="task",
        score=None,
        record_defaults=RECORD_DEFAULTS,
        follow=flow,
        one_per_worker=True,
    )
    show = (not quiet) and (sys.stderr.isatty() if progress is None else progress)
    quiet_log = (lambda msg: None) if quiet and log is None else log
    out = Path(out_dir)
    with FolderLock(out), worker_weather(grid_w) as worker_setup:
        streams = Streams(out, setup, records=RUNS_FILE, payloads=RESULTS_FILE, payload_key="result")
        make = executor_factory(jobs, dask, 1024, mp_context, worker_setup=worker_setup)
        run = run_stage(stage, streams, make, retry_failed=retry_failed, show_progress=show, log=quiet_log)
        summary, paths = write_pipeline_outputs(
            out,
            flow,
            problem=problem,
            weather=grid_w,
            inputs=inputs,
            setup=setup,
            interrupted=run.interrupted,
            wall_time_s=time.perf_counter() - t_start,
        )
    result = SweepResult(out, summary, flow.records, run.ran, run.skipped, run.interrupted, paths, run.backend)
    if run.stopped is not None:
        raise SweepStopped(f"{run.stopped}; what finished is kept in {out}", result)
    if run.signum is not None:
        raise SweepInterrupted(result, run.signum)
    return result
