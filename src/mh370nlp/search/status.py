"""The statuses of a task's record, and which of them a resume re-runs.

``ok``: the task succeeded.  Permanent failures (deterministic: re-run only with ``--retry-failed``):
``solver-failed`` (IPOPT did not converge), ``outside-weather`` (the solved trajectory leaves the weather grid),
``infeasible`` (a hard fuel constraint cannot be met at that flight level), ``error`` (the task raised, e.g. a
user error).  Transient failures (the machine's fault, not the task's: a
re-run of the same command re-runs them): ``timeout`` (no result within the stage's timeout, retries used up),
``worker-died`` (its worker process died, retries used up).
"""

from __future__ import annotations

OK = "ok"
SOLVER_FAILED = "solver-failed"
OUTSIDE_WEATHER = "outside-weather"
INFEASIBLE = "infeasible"
ERROR = "error"
TIMEOUT = "timeout"
WORKER_DIED = "worker-died"

STATUSES = (OK, SOLVER_FAILED, OUTSIDE_WEATHER, INFEASIBLE, ERROR, TIMEOUT, WORKER_DIED)
PERMANENT_FAILURES = (SOLVER_FAILED, OUTSIDE_WEATHER, INFEASIBLE, ERROR)
TRANSIENT_FAILURES = (TIMEOUT, WORKER_DIED)


def is_final(record: dict, *, retry_failed: bool = False, has_payload: bool = True) -> bool:
    """Whether a resume keeps ``record`` (the latest of its task) instead of re-running the task: a success
    whose payload is at hand, or a permanent failure (unless ``retry_failed``).  Transient failures never."""
    status = record.get("status")
    if status == OK:
        return bool(record.get("success")) and has_payload
    return status in PERMANENT_FAILURES and not retry_failed
