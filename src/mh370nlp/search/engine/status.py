"""The statuses of a task's record, and which of them a resume re-runs.

``ok``: the task succeeded.  Permanent failures (deterministic: re-run only with ``--retry-failed``):
``solver-failed`` (IPOPT did not converge), ``outside-weather`` (the solved trajectory leaves the weather grid),
``infeasible`` (a hard fuel constraint cannot be met at that flight level), ``error`` (the task raised, e.g. a
user error).  Transient failures (the machine's fault, not the task's: a re-run of the same command re-runs
them): ``timeout`` (no result within the stage's timeout, retries used up), ``worker-died`` (its worker process
died, retries used up).

The engine knows nothing of what a task computes; these words are the vocabulary its records share with the
task functions that fill them (a task function says which one applies, from the facts it has).
"""

from __future__ import annotations

from enum import StrEnum


class Status(StrEnum):
    """The status of a task's record (its value is the word written to ``runs.jsonl``)."""

    OK = "ok"
    SOLVER_FAILED = "solver-failed"
    OUTSIDE_WEATHER = "outside-weather"
    INFEASIBLE = "infeasible"
    ERROR = "error"
    TIMEOUT = "timeout"
    WORKER_DIED = "worker-died"

    @property
    def permanent(self) -> bool:
        """A failure that a plain re-run keeps (only ``--retry-failed`` runs the task again)."""
        return self in PERMANENT_FAILURES

    @property
    def transient(self) -> bool:
        """A failure that was the machine's fault: a re-run runs the task again."""
        return self in TRANSIENT_FAILURES


STATUSES = tuple(Status)
PERMANENT_FAILURES = frozenset({Status.SOLVER_FAILED, Status.OUTSIDE_WEATHER, Status.INFEASIBLE, Status.ERROR})
TRANSIENT_FAILURES = frozenset({Status.TIMEOUT, Status.WORKER_DIED})


def is_final(record: dict, *, retry_failed: bool = False, has_payload: bool = True) -> bool:
    """Whether a resume keeps ``record`` (the latest of its task) instead of re-running the task: a success
    whose payload is at hand, or a permanent failure (unless ``retry_failed``).  Transient failures never."""
    status = record.get("status")
    if status == Status.OK:
        return bool(record.get("success")) and has_payload
    return status in PERMANENT_FAILURES and not retry_failed
