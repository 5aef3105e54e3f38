"""`Services`: the application services one server process runs, shared by REST and UI.

`build_services(settings)` wires a `RecordingStore`, a `JobRunner` (local worker
processes, Ray tasks with `settings.executor == "ray"`, or the executor given) and a
`LiveSession` over one data dir. The
studio UI receives the same object in-process; neither face owns them.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

from server.executor import Executor
from server.job_kinds import JobContext, JobKinds
from server.jobs import JobRunner
from server.live import LiveSession
from server.live_types import LiveAdapter
from server.settings import Settings
from server.store import RecordingStore

log = logging.getLogger(__name__)


@dataclass
class Services:
    settings: Settings
    store: RecordingStore
    jobs: JobRunner
    live: LiveSession

    def start(self) -> None:
        """Salvage partial recordings, then start the job runner and the live session."""
        for path in self.store.recover():
            log.warning("salvaged partial recording %s", path)
        self.jobs.start()
        self.live.start()

    def stop(self) -> None:
        self.live.stop()
        self.jobs.stop()


def build_services(
    settings: Settings,
    *,
    kinds: JobKinds | None = None,
    executor: Executor | None = None,
    live_adapter: Callable[[], LiveAdapter] | None = None,
) -> Services:
    """The services of one data dir (not started: see `Services.start`). With
    `settings.executor == "ray"` and no `executor`, jobs run on a `RayExecutor`, which
    connects (or starts a local Ray) and probes the cluster's nodes now."""
    if executor is None and settings.executor == "ray":
        from server.ray_executor import RayExecutor

        executor = RayExecutor(settings.ray_address, data_dir=settings.data_dir)
    store = RecordingStore(settings.data_dir)
    context = JobContext(data_dir=settings.data_dir, recordings=store.paths)
    runner = JobRunner(context, settings.max_workers, kinds=kinds, executor=executor)
    live = LiveSession(live_adapter, settings.data_dir)
    return Services(settings=settings, store=store, jobs=runner, live=live)
