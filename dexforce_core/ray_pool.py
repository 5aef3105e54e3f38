"""The pool's Ray backend: one Ray task per item, at most `workers` running at once.

Each task runs `run_item`, which builds the pool's state with `init(*initargs)` the
first time a Ray worker process sees the pool's token and keeps it (the few most
recent pools' states per process), so every worker compiles its task scene once. The
initargs go to the object store once per pool. Tasks are not retried: a replay that
crashed a worker would crash the next one too, and a crash is reported, never hidden.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
from collections.abc import Callable
from typing import Any

from dexforce_core import raycluster
from dexforce_core.pool import Done, EpisodePool, WorkerCrashedError, new_token, run_timed

log = logging.getLogger(__name__)

MAX_STATES = 4
_states: collections.OrderedDict[str, Any] = collections.OrderedDict()
_remote: Any = None


def run_item(token: str, init: Callable[..., Any], boxed: list, fn: Callable, item: Any) -> Done:
    """Inside a Ray worker: `fn(state, item)` with this pool's state (built on first use),
    as a `Done` with ticket -1. `boxed` is `[ObjectRef of initargs]`, boxed so Ray
    fetches it only when needed; an initialiser's error propagates as the task's."""
    import ray

    state = _states.get(token)
    if state is None:
        state = init(*ray.get(boxed[0]))
        _states[token] = state
        while len(_states) > MAX_STATES:
            _states.popitem(last=False)
    _states.move_to_end(token)
    return run_timed(-1, fn, state, item)


def _task() -> Any:
    global _remote
    if _remote is None:
        import ray

        _remote = ray.remote(num_cpus=1, max_retries=0)(run_item)
    return _remote


class RayPool(EpisodePool):
    """Items as Ray tasks on the connected cluster (connecting first if needed)."""

    backend = "ray"

    def __init__(
        self, init: Callable[..., Any], initargs: tuple, workers: int | None, items: int | None
    ) -> None:
        super().__init__()
        import ray

        raycluster.connect()
        self._ray = ray
        self.workers = workers or raycluster.cluster_cpus()
        if items is not None:
            self.workers = max(1, min(self.workers, items))
        self._token = new_token()
        self._init = init
        self._boxed = [ray.put(initargs)]
        self._pending: collections.deque[tuple[int, Callable, Any]] = collections.deque()
        self._running: dict[Any, int] = {}  # ObjectRef -> ticket

    def _submit(self, ticket: int, fn: Callable[[Any, Any], Any], item: Any) -> None:
        self._pending.append((ticket, fn, item))
        self._dispatch()

    def _dispatch(self) -> None:
        while self._pending and len(self._running) < self.workers:
            ticket, fn, item = self._pending.popleft()
            ref = _task().remote(self._token, self._init, self._boxed, fn, item)
            self._running[ref] = ticket

    def _next(self) -> Done:
        (ref,), _ = self._ray.wait(list(self._running), num_returns=1)
        ticket = self._running.pop(ref)
        try:
            done = dataclasses.replace(self._ray.get(ref), ticket=ticket)
        except self._ray.exceptions.RayTaskError as exc:
            cause = getattr(exc, "cause", None)
            done = Done(ticket, error=cause if isinstance(cause, BaseException) else exc)
        except self._ray.exceptions.RayError as exc:  # crashed worker, dead node, lost object
            done = Done(ticket, error=WorkerCrashedError(f"worker crashed: {exc}"))
        self._dispatch()
        return done

    def close(self) -> None:
        for ref in self._running:
            self._ray.cancel(ref)  # abandoned work; no force: the worker stays warm
        self._running.clear()
        self._pending.clear()
        self.outstanding = 0
