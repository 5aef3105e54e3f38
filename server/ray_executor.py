"""`RayExecutor`: jobs as Ray tasks on a local or remote cluster, behind `Executor`.

Each job is one Ray task running `server.worker.run_job` (the local executor's code),
so results and failure messages read the same on both executors. The task reserves
no CPU: it coordinates, and the episodes it fans out (`dexforce_core.pool`, which
picks Ray inside a Ray worker) each reserve one; were the job to hold a CPU, a pool
asking for every CPU of a small cluster would wait on itself.

Events, as `Executor` promises: progress goes through a small actor (`ProgressBoard`,
the latest value per job) that the monitor thread polls; a result gives succeeded, a
job error failed with its cause; cancel is `ray.cancel(force=True, recursive=True)`
(the job and its episodes) and gives cancelled; a crashed worker or a dead node makes
the task's result an error, reported as failed "worker crashed: ...". Tasks are never
retried, so no job runs twice and none is left waiting.

Ray gets only what the job table allows: a function path of a registered job kind and
its validated keyword arguments; no entrypoint, no runtime_env. At start the executor
checks that every node sees the data dir and runs the same code (`cluster_probe`).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dexforce_core import raycluster
from server.cluster_probe import probe_nodes
from server.executor import EventSink, Executor, WorkerEvent
from server.worker import PROGRESS_INTERVAL_S, run_job, throttled

log = logging.getLogger(__name__)


class ProgressBoard:
    """A Ray actor: jobs post progress, the executor takes the latest per job."""

    def __init__(self) -> None:
        self._latest: dict[str, tuple[float, str]] = {}

    def report(self, key: str, fraction: float, message: str) -> None:
        self._latest[key] = (fraction, message)

    def take(self) -> dict[str, tuple[float, str]]:
        latest, self._latest = self._latest, {}
        return latest

    def flush(self) -> None:
        """Returns once every report sent before it by the same caller is in (Ray runs
        one caller's calls to an actor in order)."""


def ray_job(fn_path: str, kwargs: dict[str, Any], board: Any, key: str) -> tuple[str, Any]:
    """Inside a Ray worker: run the job, posting progress to `board` under `key`."""
    import ray

    def post(fraction: float, message: str) -> None:
        board.report.remote(key, fraction, message)

    outcome = run_job(fn_path, kwargs, throttled(post))
    ray.get(board.flush.remote())  # the last progress is in before the result is ready
    return outcome


@dataclass(eq=False)
class _RayJob:
    key: str
    ref: Any  # ray.ObjectRef of ("result"|"error", payload)
    on_event: EventSink
    cancelled: bool = False


class RayExecutor(Executor):
    """Jobs as Ray tasks; see the module docstring.

    `address` None starts a local cluster (loopback only, token auth, no dashboard);
    "auto" or HOST:PORT joins one. `data_dir`, when given, is probed on every node
    (ConfigError when a node cannot see it or runs other code).
    """

    def __init__(
        self, address: str | None = None, *, data_dir: Path | None = None, poll_s: float = 0.1
    ) -> None:
        import ray

        self._ray = ray
        self._owns_cluster = raycluster.connect(address)
        if data_dir is not None:
            probe_nodes(Path(data_dir))
        board: Any = ray.remote(num_cpus=0, max_restarts=-1)(ProgressBoard).remote()
        ray.get(board.take.remote())  # up before any job reports to it
        self._board = board
        self._task = ray.remote(num_cpus=0, max_retries=0)(ray_job)
        self._jobs: dict[Any, _RayJob] = {}
        self._lock = threading.Lock()
        self._poll = poll_s
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._monitor, name="ray-jobs", daemon=True)
        self._thread.start()

    def submit(self, fn_path: str, kwargs: dict[str, Any], on_event: EventSink) -> object:
        key = uuid.uuid4().hex
        job = _RayJob(key, self._task.remote(fn_path, kwargs, self._board, key), on_event)
        with self._lock:
            self._jobs[job.ref] = job
        return job

    def cancel(self, handle: object) -> None:
        if not isinstance(handle, _RayJob):
            raise TypeError("not a RayExecutor handle")
        with self._lock:
            if handle.ref not in self._jobs or handle.cancelled:
                return
            handle.cancelled = True
        self._ray.cancel(handle.ref, force=True, recursive=True)

    def shutdown(self) -> None:
        self._stopping.set()
        self._thread.join(timeout=10)
        with self._lock:
            jobs, self._jobs = list(self._jobs.values()), {}
        for job in jobs:
            with contextlib.suppress(Exception):
                self._ray.cancel(job.ref, force=True, recursive=True)
        with contextlib.suppress(Exception):
            self._ray.kill(self._board)
        if self._owns_cluster:
            raycluster.shutdown()

    def _monitor(self) -> None:
        while not self._stopping.is_set():
            try:
                self._poll_once()
            except Exception:  # a broken callback or a Ray hiccup must not stop the monitor
                log.exception("Ray job monitor failed")
                self._stopping.wait(self._poll)

    def _poll_once(self) -> None:
        with self._lock:
            jobs = dict(self._jobs)
        if not jobs:
            self._stopping.wait(self._poll)
            return
        ready, _ = self._ray.wait(list(jobs), num_returns=len(jobs), timeout=self._poll)
        by_key = {j.key: j for j in jobs.values()}
        progress = self._ray.get(self._board.take.remote(), timeout=max(5.0, PROGRESS_INTERVAL_S))
        for key, (fraction, message) in progress.items():
            job = by_key.get(key)
            if job is not None and not job.cancelled:
                job.on_event(WorkerEvent("progress", fraction, message))
        for ref in ready:
            with self._lock:
                job = self._jobs.pop(ref, None)
            if job is not None:
                job.on_event(self._terminal(job))

    def _terminal(self, job: _RayJob) -> WorkerEvent:
        try:
            kind, payload = self._ray.get(job.ref)
        except self._ray.exceptions.RayError as exc:
            if job.cancelled:
                return WorkerEvent("cancelled", message="cancelled")
            return WorkerEvent("failed", message=f"worker crashed: {_first_line(exc)}")
        if job.cancelled:
            return WorkerEvent("cancelled", message="cancelled")
        if kind == "result":
            return WorkerEvent("succeeded", 1.0, "done", result=payload)
        return WorkerEvent("failed", message=str(payload))


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"[:300]
