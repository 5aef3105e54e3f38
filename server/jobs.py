"""`JobRunner`: submit, queue, run, cancel and remember jobs.

Jobs are validated on submission (typed parameters of their `JobKind`, then its
`prepare`, which checks references such as recordings), queued, and started on the
executor while fewer than `max_workers` run. Every state change is written to SQLite;
progress is kept in memory at full rate and written at most every `PERSIST_S`.

Start-up marks every job that the database still calls queued or running as
`interrupted`: its worker died with the previous server process. Stopping the runner
does the same to the jobs it was running (a training run resumes with a new job).
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections import deque
from typing import Any

from pydantic import BaseModel, ValidationError

from dexforce_core.errors import ConfigError, DexForceError, NotFoundError
from dexforce_core.recording.paths import SUFFIX
from server.executor import EventSink, Executor, LocalExecutor, WorkerEvent
from server.job_kinds import JobContext, JobKinds, default_kinds
from server.jobdb import DB_NAME, JobDB, JobRecord
from server.paths import relative
from server.worker import jsonable

log = logging.getLogger(__name__)

PERSIST_S = 0.5


class JobStateError(DexForceError):
    """The job is not in a state that allows the request (e.g. cancel a finished job)."""


class JobRunner:
    """Runs jobs on an `Executor`, at most `max_workers` at once; see the module docstring."""

    def __init__(
        self,
        context: JobContext,
        max_workers: int,
        kinds: JobKinds | None = None,
        executor: Executor | None = None,
    ) -> None:
        self.ctx = context
        self.kinds = kinds if kinds is not None else default_kinds()
        self.max_workers = max_workers
        self._executor = executor
        self._db: JobDB | None = None
        self._lock = threading.Condition()
        self._active: dict[str, JobRecord] = {}
        self._handles: dict[str, object] = {}
        self._queue: deque[str] = deque()
        self._kwargs: dict[str, dict[str, Any]] = {}
        self._persisted: dict[str, float] = {}

    def start(self) -> None:
        """Open the database, mark orphaned jobs interrupted, start the executor."""
        self._db = JobDB(self.ctx.data_dir / DB_NAME)
        n = self._db.interrupt_active(time.time(), "interrupted: the server stopped while it ran")
        if n:
            log.warning("marked %d job(s) interrupted after a restart", n)
        if self._executor is None:
            self._executor = LocalExecutor()

    def stop(self) -> None:
        """Stop every worker; their jobs (and queued ones) become `interrupted`."""
        with self._lock:
            active = list(self._active.values())
            self._queue.clear()
            self._active.clear()
        if self._executor is not None:
            self._executor.shutdown()
        for job in active:
            self._save(
                job.evolve(
                    state="interrupted", message="interrupted: server stopped", finished=time.time()
                )
            )
        if self._db is not None:
            self._db.close()

    def submit(self, kind: str, params: BaseModel | dict[str, Any]) -> JobRecord:
        """Validate and queue a job; ConfigError (with the reasons) on bad parameters."""
        job_kind = self.kinds.get(kind)
        raw = params.model_dump() if isinstance(params, BaseModel) else params
        try:
            model = job_kind.params.model_validate(raw)
        except ValidationError as exc:
            raise ConfigError(f"invalid {kind} parameters: {_errors_text(exc)}") from None
        kwargs = job_kind.prepare(model, self.ctx)
        job = JobRecord(
            id=uuid.uuid4().hex[:16],
            kind=kind,
            params=jsonable(model.model_dump(mode="json")),
            state="queued",
            created=time.time(),
        )
        with self._lock:
            self._active[job.id] = job
            self._kwargs[job.id] = kwargs
            self._queue.append(job.id)
            self._save(job)
            self._pump()
        return self.get(job.id)

    def get(self, job_id: str) -> JobRecord:
        """The job's current record; NotFoundError if there is none."""
        with self._lock:
            job = self._active.get(job_id)
        if job is None and self._db is not None:
            job = self._db.get(job_id)
        if job is None:
            raise NotFoundError(f"no job {job_id!r}")
        return job

    def list(
        self, state: str | None = None, kind: str | None = None, limit: int = 100
    ) -> list[JobRecord]:
        """Newest first; active jobs show their live progress."""
        if self._db is None:
            return []
        rows = self._db.list(state=state, kind=kind, limit=limit)
        with self._lock:
            return [self._active.get(r.id, r) for r in rows]

    def active_count(self) -> int:
        """Jobs queued or running now."""
        with self._lock:
            return len(self._active)

    def cancel(self, job_id: str) -> JobRecord:
        """Cancel a queued or running job; JobStateError if it already ended."""
        with self._lock:
            job = self._active.get(job_id)
            if job is None:
                self.get(job_id)  # NotFoundError for unknown ids
                raise JobStateError(
                    f"job {job_id} already ended; only queued or running jobs can be cancelled"
                )
            if job.state == "queued":
                self._queue.remove(job_id)
                self._finish(job.evolve(state="cancelled", message="cancelled before it started"))
                return self.get(job_id)
            handle = self._handles[job_id]
        if self._executor is not None:
            self._executor.cancel(handle)
        return self.get(job_id)

    def wait(self, job_id: str, timeout: float | None = None) -> JobRecord:
        """Block until the job ends (or `timeout` s pass); return its record."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._lock:
            while job_id in self._active:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    break
                self._lock.wait(left)
        return self.get(job_id)

    # -- internals (called with self._lock held unless noted) --

    def _pump(self) -> None:
        running = sum(1 for j in self._active.values() if j.state == "running")
        while self._queue and running < self.max_workers and self._executor is not None:
            job_id = self._queue.popleft()
            job = self._active[job_id].evolve(
                state="running", started=time.time(), message="starting"
            )
            self._active[job_id] = job
            self._save(job)
            fn_path = self.kinds.get(job.kind).fn_path
            kwargs = self._kwargs.pop(job_id)
            try:
                self._handles[job_id] = self._executor.submit(fn_path, kwargs, self._sink(job_id))
            except Exception as exc:  # e.g. cannot fork: the job fails, the API stays up
                log.exception("could not start job %s", job_id)
                self._finish(job.evolve(state="failed", message=f"could not start worker: {exc}"))
                continue
            running += 1

    def _sink(self, job_id: str) -> EventSink:
        def on_event(event: WorkerEvent) -> None:  # called from the executor's thread
            with self._lock:
                job = self._active.get(job_id)
                if job is not None:
                    self._apply(job, event)

        return on_event

    def _apply(self, job: JobRecord, event: WorkerEvent) -> None:
        if event.kind == "progress":
            job = job.evolve(progress=event.fraction, message=event.message)
            self._active[job.id] = job
            if time.monotonic() - self._persisted.get(job.id, 0.0) > PERSIST_S:
                self._save(job)
            self._lock.notify_all()
            return
        result = None if event.result is None else self._link(event.result)
        progress = 1.0 if event.kind == "succeeded" else job.progress
        self._finish(
            job.evolve(state=event.kind, message=event.message, result=result, progress=progress)
        )
        self._pump()

    def _finish(self, job: JobRecord) -> None:
        job = job.evolve(finished=time.time())
        self._active.pop(job.id, None)
        self._handles.pop(job.id, None)
        self._kwargs.pop(job.id, None)
        self._persisted.pop(job.id, None)
        self._save(job)
        self._lock.notify_all()
        log.info("job %s (%s) %s: %s", job.id, job.kind, job.state, job.message)

    def _save(self, job: JobRecord) -> None:
        if self._db is not None:
            self._db.put(job)
            self._persisted[job.id] = time.monotonic()

    def _link(self, result: dict[str, Any]) -> dict[str, Any]:
        """The result with data-dir paths made relative, plus `outputs` listing what it made."""
        recordings: list[dict[str, str]] = []
        files: list[str] = []

        def walk(value: Any) -> Any:
            if isinstance(value, dict):
                return {k: walk(v) for k, v in value.items()}
            if isinstance(value, list):
                return [walk(v) for v in value]
            if isinstance(value, str) and ("/" in value or "\\" in value):
                rel = relative(self.ctx.data_dir, value)
                if rel is not None and (self.ctx.data_dir / rel).exists():
                    _note(rel, recordings, files)
                    return rel
            return value

        linked = walk(result)
        linked["outputs"] = {"recordings": recordings, "files": files}
        return linked


def _note(rel: str, recordings: list[dict[str, str]], files: list[str]) -> None:
    parts = rel.split("/")
    if len(parts) == 2 and parts[1].endswith(SUFFIX):
        ref = {"task": parts[0], "id": parts[1][: -len(SUFFIX)], "path": rel}
        if ref not in recordings:
            recordings.append(ref)
    elif rel not in files:
        files.append(rel)


def _errors_text(exc: ValidationError) -> str:
    return "; ".join(
        f"{'.'.join(map(str, e['loc'])) or 'params'}: {e['msg']}" for e in exc.errors()
    )
