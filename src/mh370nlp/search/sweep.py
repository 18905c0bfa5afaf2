"""The multistart sweep: solve the NLP from every point of the start boxes, group the optima, tabulate them.

``run_sweep(problem, out_dir)`` builds the start grid (the cartesian product of the axes of each selected box
of ``[sweep.starts]``), solves every start not already finished in ``out_dir`` and writes:

- ``runs.jsonl``: one line per finished start (streamed: append, flush, fsync), the resume record;
- ``solutions.jsonl``: the full solution document of every successful start (streamed the same way);
- ``summary.json``: the counts, the distinct optima (clusters) and each cluster's best solution in full
  (schema ``mh370nlp/schemas/summary.schema.json``, validated on write);
- the tables of :func:`mh370nlp.tables.write_tables` (consistent.csv/.md, flight_levels.csv/.md,
  endpoints.geojson).

The sweep runs in-process (``jobs=1``), in local worker processes (a ``spawn`` ProcessPoolExecutor: CasADi
objects are never shared across a fork; each worker builds its solvers lazily, one per flight level, and
re-uses them), or on a ``dask.distributed`` cluster.  Workers receive the problem's path, the overrides of the
problem file and the weather path, never CasADi objects.  A start that exceeds ``sweep.timeout_s`` or whose
worker dies is retried ``sweep.retries`` times, then recorded as ``timeout`` / ``worker-died``.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import inspect
import itertools
import json
import math
import os
import socket
import sys
import threading
import time
import warnings
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field, fields, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .. import __version__
from ..core.errors import Mh370Error, ProblemFileError
from ..inputs.problem import PARAMS, Bound, Problem, check_against_weather, load_problem, resolve_weather_path
from ..results.documents import SWEEP_KIND, write_document
from ..results.io import json_safe

SUMMARY_SCHEMA_VERSION = "1.0"
SUMMARY_KIND = SWEEP_KIND
RUNS_FILE = "runs.jsonl"
SOLUTIONS_FILE = "solutions.jsonl"
SUMMARY_FILE = "summary.json"

# run statuses: "ok" (IPOPT converged), "solver-failed" (IPOPT did not), "error" (the task raised),
# "timeout" (over sweep.timeout_s, retries used up), "worker-died" (its worker died, retries used up)
STATUSES = ("ok", "solver-failed", "error", "timeout", "worker-died")
FAILED_STATUSES = ("solver-failed", "error", "timeout", "worker-died")

# Test-only hooks (comma-separated start ids): the task kills its worker process (os._exit(1)), or sleeps
# MH370NLP_SWEEP_SLEEP_S seconds, on its first MH370NLP_SWEEP_HOOK_TIMES attempts (default 1; a marker file
# in the output folder counts them).  Never active in-process (jobs=1).
CRASH_ENV = "MH370NLP_SWEEP_CRASH_ON"
SLEEP_ENV = "MH370NLP_SWEEP_SLEEP_ON"
SLEEP_S_ENV = "MH370NLP_SWEEP_SLEEP_S"
HOOK_TIMES_ENV = "MH370NLP_SWEEP_HOOK_TIMES"

# fields of a Problem that do not change a solve (everything else goes into the setup id)
_NOT_SETUP = ("path", "sha256", "name", "description", "reference", "search", "sweep", "extra", "weather_path")


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: the finished runs are kept (and summarised); ``result`` says how far it got."""

    def __init__(self, result: SweepResult):
        super().__init__(f"interrupted after {result.counts['done']} of {result.counts['starts']} starts")
        self.result = result


# ------------------------------------------------------------------------------------ the grid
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
    sw = _settings(problem)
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
            for k in names:
                b = eff.bounds[k]
                if not b.lower - 1e-9 <= params[k] <= b.upper + 1e-9:
                    raise ProblemFileError(
                        problem.path,
                        f"sweep.starts.{box}.{problem.param_key(k)}",
                        f"{params[k]:g} outside the sweep bounds [{b.lower:g}, {b.upper:g}]",
                    )
            out.append(Start(start_id(box, params), box, params))
    seen: set[str] = set()
    unique = [s for s in out if not (s.id in seen or seen.add(s.id))]
    return sorted(unique, key=lambda s: s.params["fl"])  # stable: box order within a flight level


def _settings(problem: Problem):
    if problem.sweep is None:
        raise ProblemFileError(problem.path, "sweep", "no [sweep] settings")
    return problem.sweep


def setup_id(problem: Problem, weather_sha256: str) -> str:
    """A hash of everything that changes a solve (the model, the bounds, the options, the weather), so that
    runs of another setup in an output folder are noticed.  Start boxes, thresholds and names do not count."""
    eff = sweep_problem(problem)
    d = {f.name: getattr(eff, f.name) for f in fields(Problem) if f.name not in _NOT_SETUP}
    d["bounds"] = {k: asdict(b) for k, b in eff.bounds.items()}
    d["weather_sha256"] = weather_sha256
    text = json.dumps(d, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def problem_overrides(problem: Problem) -> dict[str, Any]:
    """The fields in which ``problem`` differs from its file (what a worker applies after loading the file)."""
    base = load_problem(Path(problem.path).resolve())
    return {
        f.name: getattr(problem, f.name) for f in fields(Problem) if getattr(problem, f.name) != getattr(base, f.name)
    }


# ----------------------------------------------------------------------------- the worker side
# Module-level caches of a worker process (or of the main process with jobs=1): the problem per setup, and
# per thread the weather grid and one built Solver per flight level.  Never rebuilt per start.
_PROBLEMS: dict[str, Problem] = {}
_WEATHER: dict[tuple, Any] = {}
_SOLVERS: dict[tuple, Any] = {}
_CACHE_LOCK = threading.Lock()


def _problem_for(task: dict) -> Problem:
    if task.get("problem") is not None:
        return task["problem"]
    key = task["setup"]
    with _CACHE_LOCK:
        prob = _PROBLEMS.get(key)
    if prob is None:
        base = load_problem(task["problem_path"])
        if base.sha256 != task["problem_sha256"]:
            raise Mh370Error(f"{task['problem_path']}: the problem file changed during the sweep")
        prob = sweep_problem(replace(base, **task["overrides"]))
        with _CACHE_LOCK:
            _PROBLEMS[key] = prob
    return prob


def _solver_for(task: dict, problem: Problem, fl: float):
    from ..nlp.solver import Solver
    from ..weather import open_weather

    tid = threading.get_ident()
    wkey = (tid, task["weather_path"], problem.weather_method, problem.weather_out_of_domain)
    skey = (tid, task["setup"], task["weather_path"])  # one NLP per worker: each start's FL is just bounds
    solver = _SOLVERS.get(skey)
    if solver is None:
        grid = _WEATHER.get(wkey)
        if grid is None:
            grid = open_weather(
                task["weather_path"], method=problem.weather_method, out_of_domain=problem.weather_out_of_domain
            )
            _WEATHER[wkey] = grid
        solver = Solver(problem, grid, fl_fixed=float(fl))
        with _CACHE_LOCK:
            _SOLVERS[skey] = solver
    return solver


def _worker_name() -> str:
    name = f"{socket.gethostname()}:{os.getpid()}"
    th = threading.current_thread()
    return name if th is threading.main_thread() else f"{name}/{th.name}"


def _hook(task: dict, env: str) -> bool:
    """A test hook on this start's first attempts (counted in a marker file), never in-process."""
    ids = [v.strip() for v in os.environ.get(env, "").split(",") if v.strip()]
    sid = task["start"]["id"]
    if task.get("in_process") or sid not in ids:
        return False
    marker = Path(task["hook_dir"]) / f".{env.lower()}-{sid}"
    fired = len(marker.read_text().split()) if marker.exists() else 0
    if fired >= int(os.environ.get(HOOK_TIMES_ENV, "1")):
        return False
    with open(marker, "a") as fh:
        fh.write(f"{os.getpid()}\n")
    return True


def run_start(task: dict) -> dict:
    """Solve one start (the task function of every backend).  Returns ``{"record": ..., "solution": ...}``:
    the run record, and the full solution document when the solve succeeded.  Never raises for a fault of the
    start; the record's status says what happened."""
    t0 = time.perf_counter()
    if _hook(task, CRASH_ENV):
        os._exit(1)
    if _hook(task, SLEEP_ENV):
        time.sleep(float(os.environ.get(SLEEP_S_ENV, "3600")))
    st = task["start"]
    record: dict[str, Any] = {"status": "error", "success": False, "error": None}
    solution = None
    try:
        problem = _problem_for(task)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            solver = _solver_for(task, problem, st["params"]["fl"])
            sol = solver.solve(dict(st["params"]))
        p = sol.parameters
        record.update(
            status="ok" if sol.success else "solver-failed",
            success=bool(sol.success),
            epsilon_km=sol.epsilon_km,
            epsilon_no_wind_km=sol.epsilon_no_wind_km,
            optimum={
                "ttt_min": p["ttt_min"],
                "tk_deg": p["tk_deg"],
                "tk_unwrapped_deg": p["tk_unwrapped_deg"],
                problem.speed_key: p[problem.speed_key],
                "fl": p["fl"],
            },
            end_point={"lat_deg": sol.end_point["lat_deg"], "lon_deg": sol.end_point["lon_deg"]},
            fuel_error_pct=sol.fuel.get("fuel_error_pct"),
            iterations=sol.solver.get("iterations"),
            ipopt_status=sol.solver.get("status"),
            solve_time_s=sol.solver.get("solve_time_s"),
        )
        if not sol.success:
            record["error"] = f"IPOPT {sol.solver.get('status')}"
        else:
            solution = json_safe(sol.to_dict())
    except Mh370Error as exc:
        record["error"] = str(exc)
    except Exception as exc:  # a fault of this start must not stop the sweep
        record["error"] = f"{type(exc).__name__}: {exc}"
    record["wall_time_s"] = time.perf_counter() - t0
    record["worker"] = _worker_name()
    return {"record": json_safe(record), "solution": solution}


def _ignore_sigint() -> None:  # worker initializer: Ctrl-C is the main process's business
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


# ------------------------------------------------------------------------------------ backends
class _InProcess:
    """jobs=1: run each task in this process, one after the other (timeouts are not enforced)."""

    capacity = 1
    group_crash = False
    name = "in-process"

    def submit(self, task):
        fut: cf.Future = cf.Future()
        fut.set_result(run_start(task))  # looked up at call time (tests count calls)
        return fut

    def wait(self, handles, timeout):
        return [(h, "done", h.result()) for h in handles]

    def settle(self, handles):
        return self.wait(handles, None)

    def kill(self, handles=()):
        pass

    def restart(self):
        pass

    def close(self, cancel=False):
        pass


class _Pool:
    """Local worker processes (spawn or forkserver).  A dead worker breaks the whole pool: every task in
    flight fails with BrokenProcessPool, and the pool is replaced."""

    group_crash = True

    def __init__(self, jobs: int, context: str = "spawn"):
        import multiprocessing

        self.capacity = jobs
        self.ctx = multiprocessing.get_context(context)
        self.name = f"{jobs} {context} worker process{'es' if jobs > 1 else ''}"
        self._new()

    def _new(self):
        self.ex = cf.ProcessPoolExecutor(max_workers=self.capacity, mp_context=self.ctx, initializer=_ignore_sigint)

    def submit(self, task):
        return self.ex.submit(run_start, task)

    @staticmethod
    def _outcome(f):
        try:
            return (f, "done", f.result())
        except cf.process.BrokenProcessPool as exc:
            return (f, "crashed", exc)
        except cf.CancelledError as exc:
            return (f, "error", exc)
        except Exception as exc:
            return (f, "error", exc)

    def wait(self, handles, timeout):
        done, _ = cf.wait(handles, timeout=timeout, return_when=cf.FIRST_COMPLETED)
        if not done:
            self._poke()
        return [self._outcome(f) for f in done]

    def _poke(self):
        """The executor notices a dead worker only when something wakes its manager thread (a worker spawned
        while it waits is not watched): wake it when a worker has died, so the pool breaks now."""
        procs = list((getattr(self.ex, "_processes", None) or {}).values())
        if any(p.exitcode is not None for p in procs):
            wakeup = getattr(self.ex, "_executor_manager_thread_wakeup", None)
            try:
                wakeup.wakeup()
            except (AttributeError, OSError, ValueError):
                pass

    def settle(self, handles):
        """Outcomes of all ``handles`` once the pool has failed them (after a crash or a kill)."""
        cf.wait(handles, timeout=60.0)
        return [self._outcome(f) for f in handles if f.done()]

    def kill(self, handles=()):
        for p in list((getattr(self.ex, "_processes", None) or {}).values()):
            try:
                p.kill()
            except (OSError, AttributeError):
                pass

    def restart(self):
        self.ex.shutdown(wait=True, cancel_futures=True)
        self._new()

    def close(self, cancel=False):
        if cancel:
            self.kill()
        self.ex.shutdown(wait=True, cancel_futures=True)


class _Dask:
    """An existing dask.distributed cluster: ``client.submit`` and ``as_completed``."""

    group_crash = False

    def __init__(self, target):
        try:
            from distributed import Client, as_completed
        except ImportError:
            raise Mh370Error("--dask needs dask.distributed (pip install 'mh370nlp[dask]')") from None
        if isinstance(target, str):
            try:
                self.client = Client(target, timeout="20s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise Mh370Error(f"--dask {target}: cannot reach the Dask scheduler: {exc}") from None
            self.own = True
        else:
            self.client, self.own = target, False
        self.capacity = max(1, sum(self.client.nthreads().values()))
        self.ac = as_completed([])
        self.name = f"Dask at {self.client.scheduler.address} ({self.capacity} threads)"

    def submit(self, task):
        fut = self.client.submit(
            run_start,
            task,
            pure=False,
            key=f"mh370nlp-sweep-{task['start']['id']}-{task['attempt']}-{time.monotonic_ns()}",
        )
        self.ac.add(fut)
        return fut

    @staticmethod
    def _outcome(f):
        from distributed import KilledWorker

        if f.status == "finished":
            return (f, "done", f.result())
        if f.status != "error":  # cancelled or lost
            return (f, "error", cf.CancelledError(f"Dask future {f.status}"))
        exc = f.exception()
        return (f, "crashed" if isinstance(exc, KilledWorker) else "error", exc)

    def wait(self, handles, timeout):
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            batch = self.ac.next_batch(block=False)
            if batch:
                return [self._outcome(f) for f in batch]
            if deadline is not None and time.monotonic() >= deadline:
                return []
            time.sleep(0.05)

    def settle(self, handles):
        return []

    def kill(self, handles=()):
        """Give up on timed-out tasks: cancel them and restart the workers running them (a cancelled task
        that is running keeps its worker thread; restarting needs a Nanny, which is Dask's default)."""
        if not handles:
            return
        try:
            addrs = self.client.run_on_scheduler(_processing_on, keys=[f.key for f in handles])
        except Exception:  # an old or unusual scheduler: cancel only
            addrs = []
        self.client.cancel(list(handles))
        if addrs:
            try:
                self.client.restart_workers(sorted(set(addrs)), timeout=120, raise_for_error=False)
            except Exception:  # the worker keeps its busy thread; the sweep goes on with the others
                pass

    def restart(self):
        pass

    def close(self, cancel=False):
        if cancel:
            try:
                self.client.cancel([f for f in self.ac.futures])
            except Exception:  # the cluster may be going away too
                pass
        if self.own:
            self.client.close()


def _processing_on(dask_scheduler=None, keys=()):
    """(run on the Dask scheduler) the addresses of the workers running the tasks ``keys``."""
    out = []
    for k in keys:
        ts = dask_scheduler.tasks.get(k)
        if ts is not None and ts.processing_on is not None:
            out.append(ts.processing_on.address)
    return out


# --------------------------------------------------------------------------------- the driver
@dataclass
class _Entry:
    start: Start
    tries: int = 0  # submissions
    charged: int = 0  # failures charged to this start (timeouts, a worker that died running it alone)
    t_submit: float = 0.0
    notes: list[str] = field(default_factory=list)


def _drive(
    backend,
    starts: list[Start],
    make_task: Callable,
    emit: Callable,
    *,
    timeout_s: float,
    retries: int,
    log: Callable[[str], None],
) -> None:
    """Run every start on ``backend``; ``emit(entry, result)`` once per start with its final result.

    At most ``backend.capacity`` tasks are in flight, so a task starts when it is submitted and the timeout
    runs from then.  When a worker dies in a process pool, every task in flight fails: a lone one is charged a
    failure; several are suspects, re-run one at a time (uncharged) so that the next death names the culprit.
    A start charged more than ``retries`` failures is recorded as failed; nothing else is lost."""
    pending: deque[_Entry] = deque(_Entry(s) for s in starts)
    suspects: deque[_Entry] = deque()
    inflight: dict[Any, _Entry] = {}

    def submit(e: _Entry) -> None:
        e.tries += 1
        e.t_submit = time.monotonic()
        inflight[backend.submit(make_task(e))] = e

    def charge(e: _Entry, status: str, why: str, requeue: deque) -> None:
        e.charged += 1
        e.notes.append(why)
        if e.charged > retries:
            emit(e, {"record": {"status": status, "success": False, "error": "; ".join(e.notes)}, "solution": None})
        else:
            log(f"start {e.start.id}: {why}; retry {e.charged} of {retries}")
            requeue.append(e)

    def handle_crash(outcomes) -> None:
        """A pool broke: settle all in flight, keep finished results, sort out the victims."""
        victims = []
        for f, kind, payload in outcomes:
            e = inflight.pop(f, None)
            if e is None:
                continue
            if kind == "done":
                emit(e, payload)
            else:
                victims.append(e)
        for f, kind, payload in backend.settle(list(inflight)):
            e = inflight.pop(f)
            if kind == "done":
                emit(e, payload)
            else:
                victims.append(e)
        victims += list(inflight.values())
        inflight.clear()
        backend.restart()
        if len(victims) == 1:
            charge(victims[0], "worker-died", "its worker process died", suspects)
        elif victims:
            log(f"a worker died with {len(victims)} starts in flight; re-running them one at a time")
            suspects.extend(victims)

    while pending or suspects or inflight:
        try:
            if suspects:
                if not inflight:
                    submit(suspects.popleft())
            else:
                while pending and len(inflight) < backend.capacity:
                    submit(pending.popleft())
        except cf.process.BrokenProcessPool:  # the pool broke between two waits
            handle_crash([])
            continue
        now = time.monotonic()
        next_deadline = min((e.t_submit + timeout_s for e in inflight.values()), default=now + 1.0)
        outcomes = backend.wait(list(inflight), timeout=max(0.05, min(1.0, next_deadline - now)))
        if backend.group_crash and any(kind == "crashed" for _, kind, _ in outcomes):
            handle_crash(outcomes)
            continue
        for f, kind, payload in outcomes:
            e = inflight.pop(f, None)
            if e is None:  # a task given up on (timed out) that finished after all
                continue
            if kind == "done":
                emit(e, payload)
            elif kind == "crashed":
                charge(e, "worker-died", f"its worker died ({type(payload).__name__})", pending)
            else:
                charge(e, "error", f"{type(payload).__name__}: {payload}", pending)
        # timeouts
        now = time.monotonic()
        late = [(f, e) for f, e in inflight.items() if now - e.t_submit > timeout_s]
        if not late or isinstance(backend, _InProcess):
            continue
        for f, _ in late:
            inflight.pop(f)
        if backend.group_crash:  # a process pool: kill the workers, keep what finished, requeue the rest
            backend.kill()
            others = list(inflight)
            for f, kind, payload in backend.settle(others):
                e = inflight.pop(f)
                if kind == "done":
                    emit(e, payload)
            for e in inflight.values():
                pending.appendleft(e)
            inflight.clear()
            backend.restart()
        else:
            backend.kill([f for f, _ in late])
        for _, e in late:
            charge(e, "timeout", f"no result within {timeout_s:g} s", pending)


# ----------------------------------------------------------------------------------- jsonl files
def _repair_tail(path: Path) -> None:
    """Drop a truncated last line (a crash while appending) so the next append starts on a fresh line."""
    if not path.exists() or path.stat().st_size == 0:
        return
    with open(path, "rb+") as fh:
        end = fh.seek(0, os.SEEK_END)
        fh.seek(end - 1)
        if fh.read(1) == b"\n":
            return
        pos = end
        while pos > 0:  # back to the last newline, a block at a time
            start = max(0, pos - (1 << 16))
            fh.seek(start)
            i = fh.read(pos - start).rfind(b"\n")
            if i >= 0:
                fh.truncate(start + i + 1)
                return
            pos = start
        fh.truncate(0)


def read_jsonl(path: str | Path) -> list[dict]:
    """The records of a JSON-lines file; a truncated or malformed line is skipped."""
    out = []
    path = Path(path)
    if not path.exists():
        return out
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            line = line.strip()
            if not line:
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(rec, dict):
                out.append(rec)
    return out


class _JsonlWriter:
    def __init__(self, path: Path):
        _repair_tail(path)
        self.fh = open(path, "a", encoding="utf-8")  # noqa: SIM115 - closed in close()

    def write(self, obj: dict) -> None:
        self.fh.write(json.dumps(obj, allow_nan=False, separators=(",", ":")) + "\n")
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


def _solution_ids(path: Path, setup: str) -> set[str]:
    return {r["id"] for r in read_jsonl(path) if r.get("setup") == setup and "id" in r and "solution" in r}


def _load_solutions(path: Path, setup: str, ids: set[str]) -> dict[str, dict]:
    """The solution documents of ``ids`` from solutions.jsonl (the last line of an id wins)."""
    out: dict[str, dict] = {}
    if not path.exists():
        return out
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(rec, dict) and rec.get("setup") == setup and rec.get("id") in ids:
                out[rec["id"]] = rec["solution"]
    return out


# ----------------------------------------------------------------------------------- clustering
@dataclass
class Cluster:
    """Optima that agree within ``cluster_tol`` in every parameter; ``best`` is the run with least epsilon."""

    best: dict
    values: dict[str, float]
    members: list[dict]

    @property
    def count(self) -> int:
        return len(self.members)


def optimum_values(record: dict, speed_key: str) -> dict[str, float]:
    """The clustered parameters of a run (internal names; TK unwrapped)."""
    o = record["optimum"]
    return {"ttt_min": o["ttt_min"], "tk_deg": o["tk_unwrapped_deg"], "speed": o[speed_key], "fl": o["fl"]}


def cluster_runs(records: Iterable[dict], tol: dict[str, float], speed_key: str) -> list[Cluster]:
    """Group the successful runs, best first: a run joins the first cluster whose best run agrees with it
    within ``tol`` in every parameter (ttt_min, tk_deg unwrapped, speed, fl), else starts a new cluster."""
    ok = sorted((r for r in records if r.get("success")), key=lambda r: (r["epsilon_km"], r["id"]))
    clusters: list[Cluster] = []
    for r in ok:
        v = optimum_values(r, speed_key)
        for c in clusters:
            if all(abs(v[k] - c.values[k]) <= tol[k] for k in PARAMS):
                c.members.append(r)
                break
        else:
            clusters.append(Cluster(best=r, values=v, members=[r]))
    return clusters


# ------------------------------------------------------------------------------------- summary
def _now_utc() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def build_summary(
    problem: Problem,
    *,
    method: str,
    weather: dict[str, Any],
    boxes: Iterable[str],
    threshold_km: float,
    records: list[dict],
    solution_docs: dict[str, dict],
    n_starts: int,
    setup: str,
    interrupted: bool = False,
    keep_all: bool = False,
    counts_update: dict[str, int] | None = None,
) -> dict[str, Any]:
    """The summary document of finished runs (their latest record per start) and the solution documents.

    ``solutions`` holds the best solution of each cluster (a sweep's distinct optima), or with ``keep_all``
    every solution document given (the grid method: every consistent grid point), best first."""
    from . import tables

    sw = _settings(problem)
    speed = problem.speed_key
    clusters = [c for c in cluster_runs(records, sw.cluster_tol, speed)]
    sols, cl_out, best_ids = [], [], []
    for c in clusters:
        # the best member whose full solution is at hand (normally the best run itself)
        member = next((m for m in c.members if m["id"] in solution_docs), None)
        if member is None:
            continue
        best_ids.append(member["id"])
        cl_out.append({"member": member, "cluster": c})
    if keep_all:
        ids = sorted(solution_docs, key=lambda i: (solution_docs[i]["epsilon_km"], i))
    else:
        ids = sorted(best_ids, key=lambda i: (solution_docs[i]["epsilon_km"], i))
    sols = [solution_docs[i] for i in ids]
    where = {i: k for k, i in enumerate(ids)}
    cl_out.sort(key=lambda x: where[x["member"]["id"]])
    for k, x in enumerate(cl_out):
        member, c = x["member"], x["cluster"]
        doc = solution_docs[member["id"]]
        cl_out[k] = {
            "index": k,
            "solution_index": where[member["id"]],
            "count": c.count,
            "epsilon_km": doc["epsilon_km"],
            "consistent": tables.is_consistent(doc, threshold_km),
            "best_start_id": member["id"],
            "box": member.get("box"),
            "parameters": {
                "ttt_min": c.values["ttt_min"],
                "tk_deg": c.values["tk_deg"] % 360.0,
                "tk_unwrapped_deg": c.values["tk_deg"],
                speed: c.values["speed"],
                "fl": c.values["fl"],
            },
            "end_point": {"lat_deg": doc["end_point"]["lat_deg"], "lon_deg": doc["end_point"]["lon_deg"]},
            "start_ids": [m["id"] for m in c.members],
        }
    by_status = {s: 0 for s in STATUSES}
    for r in records:
        by_status[r.get("status", "error")] = by_status.get(r.get("status", "error"), 0) + 1
    done = len(records)
    succeeded = sum(1 for r in records if r.get("success"))
    counts = {
        "starts": n_starts,
        "done": done,
        "succeeded": succeeded,
        "failed": done - succeeded,
        "pending": max(n_starts - done, 0),
        "clusters": len(cl_out),
        "consistent": sum(1 for d in sols if tables.is_consistent(d, threshold_km)),
        **(counts_update or {}),
    }
    spread = tables.endpoint_spread_summary(tables.endpoint_spread(sols, threshold_km))
    return {
        "schema_version": SUMMARY_SCHEMA_VERSION,
        "kind": SUMMARY_KIND,
        "created_utc": _now_utc(),
        "software": {"mh370nlp": __version__},
        "problem": {"name": problem.name, "path": problem.path, "sha256": problem.sha256},
        "weather": weather,
        "method": method,
        "setup": setup,
        "boxes": list(boxes),
        "threshold_km": threshold_km,
        "cluster_tol": {problem.param_key(k): v for k, v in sw.cluster_tol.items()},
        "bounds": {
            problem.param_key(k): {"lower": b.lower, "upper": b.upper, "free": b.free}
            for k, b in sweep_problem(problem).bounds.items()
        },
        "counts": counts,
        "status_counts": by_status,
        "interrupted": interrupted,
        "solutions": sols,
        "clusters": cl_out,
        "endpoint_spread": spread,
    }


def write_outputs(out_dir: Path, summary: dict[str, Any]) -> list[Path]:
    """Validate and write summary.json, then the tables of its solutions (all atomically)."""
    from . import tables

    paths = [write_document(out_dir / SUMMARY_FILE, summary, indent=1)]
    return paths + tables.write_tables(out_dir, summary["solutions"], summary["threshold_km"])


# --------------------------------------------------------------------------------------- result
@dataclass
class SweepResult:
    """What a sweep left in ``out_dir``: the summary document, the run records of its grid, and how many
    starts this call ran (the rest were finished before)."""

    out_dir: Path
    summary: dict[str, Any]
    records: list[dict]
    ran: int
    skipped: int
    interrupted: bool = False
    paths: list[Path] = field(default_factory=list)
    backend: str = ""

    @property
    def counts(self) -> dict[str, int]:
        return self.summary["counts"]

    @property
    def solutions(self) -> list[dict]:
        return self.summary["solutions"]

    @property
    def clusters(self) -> list[dict]:
        return self.summary["clusters"]

    def report(self, *, top: int = 10) -> str:
        from . import tables

        s = self.summary
        return tables.format_report(s["solutions"], s["threshold_km"], s["counts"], top=top)


def _weather_info(grid, path: str) -> dict[str, Any]:
    return {
        "file": Path(str(grid.path)).name,
        "path": str(path),
        "sha256": grid.sha256 or "",
        "method": grid.method,
        "out_of_domain": grid.out_of_domain,
    }


def _open_weather(problem: Problem, weather: str | None):
    from ..weather import open_weather

    wpath = str(Path(resolve_weather_path(problem, weather)).resolve())
    grid = open_weather(wpath, method=problem.weather_method, out_of_domain=problem.weather_out_of_domain)
    check_against_weather(sweep_problem(problem), grid)
    return wpath, grid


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
) -> SweepResult:
    """Run the multistart sweep of ``problem`` into ``out_dir`` (see the module doc).

    ``jobs``: local worker processes (default ``os.cpu_count()``; 1 runs in this process).  ``dask``: a
    scheduler address or a ``distributed.Client`` (then ``jobs`` is ignored).  ``boxes``: start boxes (default
    ``sweep.boxes``).  Starts already in ``out_dir/runs.jsonl`` are skipped (``retry_failed`` re-runs the
    failed ones).  ``progress``: show a tqdm bar on stderr (default: when stderr is a terminal and not quiet).
    Ctrl-C raises :class:`SweepInterrupted` after keeping and summarising what finished."""
    global _ACTIVE_BAR
    if not isinstance(problem, Problem):
        problem = load_problem(problem)
    sw = _settings(problem)
    threshold_km = float(sw.threshold_km if threshold_km is None else threshold_km)
    boxes = tuple(boxes) if boxes else sw.boxes
    wpath, grid = _open_weather(problem, None if weather is None else str(weather))
    starts = start_grid(problem, boxes)
    setup = setup_id(problem, grid.sha256 or "")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs_path, sols_path = out / RUNS_FILE, out / SOLUTIONS_FILE
    if log is None:
        log = (lambda msg: None) if quiet else (lambda msg: _tqdm_write(f"mh370nlp: {msg}"))

    # ---- resume: the latest record of each start of this grid
    grid_ids = {s.id for s in starts}
    latest: dict[str, dict] = {}
    for r in read_jsonl(runs_path):
        if r.get("setup") != setup:
            raise Mh370Error(
                f"{runs_path}: holds runs of another setup ({r.get('setup')}) than this sweep ({setup}): the model, "
                "the bounds, the solver options or the weather differ; write to another folder (-o) or delete it"
            )
        if r.get("id") in grid_ids and r.get("status") in STATUSES:
            latest[r["id"]] = r
    have_solution = _solution_ids(sols_path, setup)
    finished = {
        i for i, r in latest.items() if (r["success"] and i in have_solution) or (not r["success"] and not retry_failed)
    }
    todo = [s for s in starts if s.id not in finished]

    # ---- run
    in_process = dask is None and (jobs == 1 or (jobs is None and (os.cpu_count() or 1) == 1))
    if dask is not None:
        backend_factory = lambda: _Dask(dask)  # noqa: E731
    elif in_process:
        backend_factory = _InProcess
    else:
        n = max(1, min(jobs or os.cpu_count() or 1, len(todo) or 1))
        backend_factory = lambda: _Pool(n, mp_context)  # noqa: E731
    base_task = {
        "problem": problem if in_process else None,
        "problem_path": str(Path(problem.path).resolve()),
        "problem_sha256": problem.sha256,
        "overrides": {} if in_process else problem_overrides(problem),
        "weather_path": wpath,
        "setup": setup,
        "in_process": in_process,
        "hook_dir": str(out),
    }

    def make_task(e: _Entry) -> dict:
        return {
            **base_task,
            "start": {"id": e.start.id, "box": e.start.box, "params": e.start.params},
            "attempt": e.tries - 1,
        }

    show = (not quiet) and (sys.stderr.isatty() if progress is None else progress)
    ran = 0
    interrupted = False
    backend_name = ""
    if todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc="sweep", unit="start", file=sys.stderr, disable=not show, dynamic_ncols=True)
        stats = {"ok": 0, "failed": 0, "best": math.inf}
        runs_w, sols_w = _JsonlWriter(runs_path), _JsonlWriter(sols_path)

        def emit(e: _Entry, result: dict) -> None:
            nonlocal ran
            rec = {
                "id": e.start.id,
                "setup": setup,
                "box": e.start.box,
                "start": {problem.param_key(k): v for k, v in e.start.params.items()},
            }
            rec.update(
                {
                    "status": "error",
                    "success": False,
                    "epsilon_km": None,
                    "optimum": None,
                    "iterations": None,
                    "wall_time_s": None,
                    "worker": None,
                    "error": None,
                }
            )
            rec.update(result["record"])
            rec["attempts"] = e.tries
            rec["finished_utc"] = _now_utc()
            if result.get("solution") is not None:  # the solution first: a run line promises its solution
                sols_w.write({"id": e.start.id, "setup": setup, "solution": result["solution"]})
            runs_w.write(rec)
            latest[e.start.id] = rec
            ran += 1
            if rec["success"]:
                stats["ok"] += 1
                stats["best"] = min(stats["best"], rec["epsilon_km"])
            else:
                stats["failed"] += 1
            bar.set_postfix(ok=stats["ok"], failed=stats["failed"], best=f"{stats['best']:.2f} km", refresh=False)
            bar.update(1)

        backend = None
        _ACTIVE_BAR = bar
        try:
            backend = backend_factory()
            backend_name = backend.name
            log(
                f"{len(starts)} starts, {len(starts) - len(todo)} finished before: running {len(todo)} on "
                f"{backend_name} into {out}"
            )
            _drive(backend, todo, make_task, emit, timeout_s=float(sw.timeout_s), retries=int(sw.retries), log=log)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if backend is not None:
                try:
                    backend.close(cancel=interrupted)
                except KeyboardInterrupt:  # a second Ctrl-C while shutting down
                    backend.close(cancel=True)
            bar.close()
            _ACTIVE_BAR = None
            runs_w.close()
            sols_w.close()

    # ---- summarise every finished start of the grid (this run's and earlier ones)
    records = [latest[s.id] for s in starts if s.id in latest]
    clusters = cluster_runs(records, sw.cluster_tol, problem.speed_key)
    docs = _load_solutions(sols_path, setup, {c.best["id"] for c in clusters})
    missing = [c for c in clusters if c.best["id"] not in docs]  # normally none: then any member will do
    if missing:
        docs.update(_load_solutions(sols_path, setup, {m["id"] for c in missing for m in c.members}))
    summary = build_summary(
        problem,
        method="nlp",
        weather=_weather_info(grid, wpath),
        boxes=boxes,
        threshold_km=threshold_km,
        records=records,
        solution_docs=docs,
        n_starts=len(starts),
        setup=setup,
        interrupted=interrupted,
    )
    paths = write_outputs(out, summary)
    result = SweepResult(out, summary, records, ran, len(starts) - len(todo), interrupted, paths, backend_name)
    if interrupted:
        raise SweepInterrupted(result)
    return result


_ACTIVE_BAR = None


def _tqdm_write(msg: str) -> None:
    if _ACTIVE_BAR is not None and not _ACTIVE_BAR.disable:
        _ACTIVE_BAR.write(msg, file=sys.stderr)
    else:
        print(msg, file=sys.stderr)


# --------------------------------------------------------------------------------- grid method
def run_grid(
    problem: Problem | str | Path,
    out_dir: str | Path,
    *,
    weather: str | Path | None = None,
    boxes: Iterable[str] | None = None,
    threshold_km: float | None = None,
    jobs: int | None = None,
) -> SweepResult:
    """The grid method (:mod:`mh370nlp.gridsearch`): the consistent solutions of ``grid_search`` over each
    search box (default: every ``[search]`` box), written like a sweep's.  ``solutions`` (and the tables) hold
    every consistent grid point; ``clusters`` groups neighbouring points (within ``cluster_tol``).
    ``counts.starts`` is the number of grid points evaluated.  ``jobs`` > 1 is passed as ``workers``."""
    try:
        from .grid import grid_search
    except ImportError as exc:
        raise Mh370Error(f"--method grid: the grid method (mh370nlp.gridsearch) is not available ({exc})") from None
    if not isinstance(problem, Problem):
        problem = load_problem(problem)
    sw = _settings(problem)
    threshold_km = float(sw.threshold_km if threshold_km is None else threshold_km)
    boxes = tuple(boxes) if boxes else tuple(problem.search)
    if not boxes:
        raise ProblemFileError(problem.path, "search", "no search box for --method grid (add [search.NAME])")
    for b in boxes:
        if b not in problem.search:
            raise Mh370Error(f"--box {b}: no search box {b!r} in [search] (have: {', '.join(problem.search)})")
    wpath, grid = _open_weather(problem, None if weather is None else str(weather))
    eff = sweep_problem(problem)
    setup = setup_id(problem, grid.sha256 or "")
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
            sid = start_id(box, {k: _param(d, problem, k) for k in PARAMS})
            p = d["parameters"]
            records.append(
                {
                    "id": sid,
                    "box": box,
                    "status": "ok" if d["success"] else "solver-failed",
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
            )
            docs[sid] = d
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = build_summary(
        problem,
        method="grid",
        weather=_weather_info(grid, wpath),
        boxes=boxes,
        threshold_km=threshold_km,
        records=records,
        solution_docs=docs,
        n_starts=len(records),
        setup=setup,
        keep_all=True,
        counts_update={"starts": n_points, "done": n_points, "succeeded": n_points, "failed": 0, "pending": 0},
    )
    paths = write_outputs(out, summary)
    return SweepResult(out, summary, records, n_points, 0, False, paths, "grid")


def _param(doc: dict, problem: Problem, k: str) -> float:
    p = doc["parameters"]
    return float(p["tk_unwrapped_deg"] if k == "tk_deg" else p[problem.param_key(k)])
