"""Where jobs run: the `Executor` interface and `LocalExecutor`, one process per job.

An executor runs `fn(**kwargs, progress=callback)` for a dotted function path
("package.module:function") somewhere else and reports `WorkerEvent`s to the callback
given at submission, from its own thread: any number of progress events, then exactly
one terminal event (succeeded, failed or cancelled). It knows nothing about job kinds,
SQLite or HTTP, so a cluster executor (Ray) can replace the local one.

`LocalExecutor` starts a fresh 'spawn' process per job:
- a process per job is what makes cancel real: the job's process group (the job and
  any pool it started, e.g. the k_f sweep's) gets SIGTERM, then SIGKILL after a grace;
- a crash (segfault, os._exit, OOM kill) only ends that process; the monitor thread
  sees its sentinel without a result and reports `failed` with the exit status;
- progress comes back over a one-way Pipe per job rather than a shared
  multiprocessing.Queue: terminating a process while it writes to a Queue can corrupt
  the Queue for every other job, a private pipe only loses that job's last message.
"""

from __future__ import annotations

import abc
import contextlib
import logging
import os
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing import connection, get_context
from typing import Any, Literal

from server.worker import worker_main

log = logging.getLogger(__name__)

EventKind = Literal["progress", "succeeded", "failed", "cancelled"]


@dataclass(frozen=True)
class WorkerEvent:
    """What a running job reports: progress (fraction 0-1, message) or its end."""

    kind: EventKind
    fraction: float = 0.0
    message: str = ""
    result: dict[str, Any] | None = None


EventSink = Callable[[WorkerEvent], None]


class Executor(abc.ABC):
    """Runs job functions away from the API process."""

    @abc.abstractmethod
    def submit(self, fn_path: str, kwargs: dict[str, Any], on_event: EventSink) -> object:
        """Start `fn_path(**kwargs, progress=...)`; return an opaque handle for `cancel`."""

    @abc.abstractmethod
    def cancel(self, handle: object) -> None:
        """Stop the job; its terminal event is `cancelled` unless it already ended."""

    @abc.abstractmethod
    def shutdown(self) -> None:
        """Stop every job and release resources; no event is reported afterwards."""


@dataclass(eq=False)
class _Proc:
    process: Any  # multiprocessing.context.SpawnProcess
    conn: connection.Connection | None
    on_event: EventSink
    outcome: tuple[str, Any] | None = None  # ("result", dict) or ("error", str)
    cancelled: bool = False
    kill_at: float | None = None
    started: float = field(default_factory=time.monotonic)


class LocalExecutor(Executor):
    """One spawned process per job on this machine; see the module docstring."""

    def __init__(self, kill_grace_s: float = 2.0, poll_s: float = 0.1) -> None:
        self._ctx = get_context("spawn")
        self._procs: list[_Proc] = []
        self._lock = threading.Lock()
        self._grace = kill_grace_s
        self._poll = poll_s
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._monitor, name="job-monitor", daemon=True)
        self._thread.start()

    def submit(self, fn_path: str, kwargs: dict[str, Any], on_event: EventSink) -> object:
        reader, writer = self._ctx.Pipe(duplex=False)
        process = self._ctx.Process(
            target=worker_main, args=(writer, fn_path, kwargs), name=f"job:{fn_path}"
        )
        process.start()
        writer.close()  # the child holds the only write end: EOF means it is gone
        proc = _Proc(process, reader, on_event)
        with self._lock:
            self._procs.append(proc)
        return proc

    def cancel(self, handle: object) -> None:
        if not isinstance(handle, _Proc):
            raise TypeError("not a LocalExecutor handle")
        with self._lock:
            if handle not in self._procs or handle.cancelled:
                return
            handle.cancelled = True
            handle.kill_at = time.monotonic() + self._grace
        _signal_group(handle.process.pid, signal.SIGTERM)

    def shutdown(self) -> None:
        self._stopping.set()
        self._thread.join(timeout=5)
        with self._lock:
            procs, self._procs = self._procs, []
        for proc in procs:
            _signal_group(proc.process.pid, signal.SIGKILL)
            proc.process.join(timeout=5)
            if proc.conn is not None:
                proc.conn.close()

    def _monitor(self) -> None:
        while not self._stopping.is_set():
            with self._lock:
                procs = list(self._procs)
            waitables = [p.conn for p in procs if p.conn is not None]
            waitables += [p.process.sentinel for p in procs]
            if not waitables:
                self._stopping.wait(self._poll)
                continue
            ready = set(connection.wait(waitables, timeout=self._poll))
            for proc in procs:
                try:
                    self._service(proc, ready)
                except Exception:  # a broken callback must not stop every other job
                    log.exception("job monitor failed on %s", proc.process.name)

    def _service(self, proc: _Proc, ready: set) -> None:
        if proc.conn is not None and proc.conn in ready:
            self._drain(proc)
        if proc.process.sentinel in ready:
            proc.process.join()
            self._drain(proc)
            with self._lock:
                self._procs.remove(proc)
            proc.on_event(_terminal(proc))
        elif proc.kill_at is not None and time.monotonic() > proc.kill_at:
            proc.kill_at = None
            _signal_group(proc.process.pid, signal.SIGKILL)

    def _drain(self, proc: _Proc) -> None:
        conn = proc.conn
        if conn is None:
            return
        try:
            while conn.poll():
                kind, *payload = conn.recv()
                if kind == "progress" and not proc.cancelled:
                    proc.on_event(WorkerEvent("progress", payload[0], payload[1]))
                elif kind in ("result", "error"):
                    proc.outcome = (kind, payload[0])
        except (EOFError, OSError):
            conn.close()
            proc.conn = None


def _terminal(proc: _Proc) -> WorkerEvent:
    if proc.cancelled:
        return WorkerEvent("cancelled", message="cancelled")
    if proc.outcome and proc.outcome[0] == "result":
        return WorkerEvent("succeeded", 1.0, "done", result=proc.outcome[1])
    if proc.outcome and proc.outcome[0] == "error":
        return WorkerEvent("failed", message=str(proc.outcome[1]))
    return WorkerEvent("failed", message=f"worker crashed: {_exit_text(proc.process.exitcode)}")


def _exit_text(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with code {code} before reporting a result"


def _signal_group(pid: int | None, sig: signal.Signals) -> None:
    # The worker made itself a process-group leader, so its own children die with it.
    if pid is None:
        return
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(pid, sig)
