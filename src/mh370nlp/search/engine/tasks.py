"""The task wrapper: what turns a task function's result, or its fault, into the record the driver streams.

Every task function of every method is written as ``fn(task) -> (fields, payload)`` and decorated with
:func:`task_function`, which makes ``{"record": ..., "payload": ...}`` (:mod:`mh370nlp.search.engine.driver`) and
holds what every record shares: the status (``ok`` unless the function says otherwise), the wall and CPU time,
the worker that ran it, and for a fault of the task the status and the one-line error.  A :class:`StopRun` (an
input changed, the cluster is gone) is not a fault of the task: it goes through and stops the run.
"""

from __future__ import annotations

import functools
import os
import socket
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from ...results.io import json_safe
from .driver import StopRun, describe
from .status import Status


def worker_name() -> str:
    """``host:pid`` of this process (and ``/thread`` outside the main thread): where a task ran."""
    name = f"{socket.gethostname()}:{os.getpid()}"
    th = threading.current_thread()
    return name if th is threading.main_thread() else f"{name}/{th.name}"


def task_function(
    fn: Callable[[dict], tuple[dict[str, Any], Any]] | None = None,
    *,
    faults: Mapping[type[Exception], Status] | None = None,
) -> Callable:
    """Decorate ``fn(task) -> (fields, payload)`` into a task function ``task -> {"record", "payload"}``.

    The record is ``{"status": "ok", "success": True, "error": None}`` updated with ``fields`` (a success
    only with the status ``ok``), then ``wall_time_s``, ``cpu_time_s`` and ``worker``.  When ``fn`` raises an
    exception of a type in ``faults`` the record has that status and the exception's message; any other exception
    (a fault of this task, which must not stop the run) is an ``error`` with
    :func:`~mh370nlp.search.engine.driver.describe`'s line.  Usable bare (``@task_function``) or with
    arguments (``@task_function(faults={...})``)."""
    known = tuple((faults or {}).items())

    def wrap(f: Callable[[dict], tuple[dict[str, Any], Any]]) -> Callable[[dict], dict]:
        @functools.wraps(f)
        def run(task: dict) -> dict:
            t0, c0 = time.perf_counter(), time.process_time()
            record: dict[str, Any] = {"status": Status.OK, "success": True, "error": None}
            payload = None
            try:
                fields, payload = f(task)
                record.update(fields)
            except StopRun:
                raise
            except Exception as exc:
                status = next((s for kind, s in known if isinstance(exc, kind)), None)
                error = str(exc) if status is not None else describe(exc)
                record.update(status=status or Status.ERROR, success=False, error=error)
                payload = None
            record["success"] = bool(record["success"]) and record["status"] == Status.OK
            record["wall_time_s"] = time.perf_counter() - t0
            record["cpu_time_s"] = time.process_time() - c0
            record["worker"] = worker_name()
            return {"record": json_safe(record), "payload": payload}

        return run

    return wrap if fn is None else wrap(fn)
