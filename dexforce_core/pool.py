"""One seam for running many independent episodes: local processes or Ray.

A pool runs `fn(state, item)` for each submitted item, where `state = init(*initargs)`
is built once per worker (a worker compiles its task scene once, not once per
episode). `fn` and `init` must be module-level functions of an importable module (they
travel by name); items, initargs and results are plain picklable values. Callers
see results, never where they ran:

- "local", 1 worker: items run in the calling process, in submission order.
- "local", N workers: N forked processes on Linux (spawned elsewhere). A forked worker
  starts in milliseconds with the caller's imports; a spawned one imports MuJoCo and
  the library again, seconds on a busy machine that the k_f sweep's second worker
  spends idle (`dexforce bench scale` measures both). Open the pool before the caller
  renders or runs torch threads: GL contexts and thread pools do not survive a fork.
- "ray": one Ray task per item (1 CPU each); the state is cached per worker process
  and pool, so a Ray worker builds it once however many items it runs.

The backend defaults to "ray" inside a Ray worker (a job the Ray executor runs), else
to $DEXFORCE_POOL, else "local"; the worker count to the backend's CPUs (the
cluster's for Ray, the CPUs this process may use locally). Results do not depend
on either: every item is computed by the same function from the same inputs.
"""

from __future__ import annotations

import abc
import collections
import contextlib
import itertools
import logging
import math
import os
import sys
import time
import uuid
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from multiprocessing import connection, get_context
from pathlib import Path
from typing import Any, Literal, get_args

from dexforce_core import raycluster
from dexforce_core.errors import ConfigError, DexForceError
from dexforce_core.validate import check_int, choice

log = logging.getLogger(__name__)

Backend = Literal["local", "ray"]
BACKENDS: tuple[Backend, ...] = get_args(Backend)
BACKEND_ENV = "DEXFORCE_POOL"
MAX_WORKERS = 1024


class WorkerCrashedError(DexForceError):
    """A pool worker died (crash, kill, lost node) while it ran an item."""


@dataclass(frozen=True)
class Done:
    """A finished item: its ticket (from `submit`) and its value, or the error it raised."""

    ticket: int
    value: Any = None
    error: BaseException | None = None
    seconds: float = 0.0
    """Wall time the item took in its worker (0 when it crashed)."""
    cpu_s: float = 0.0
    """CPU time of the worker's process for the item."""

    def result(self) -> Any:
        """The value; raises the item's error."""
        if self.error is not None:
            raise self.error
        return self.value


def local_cpus() -> int:
    """CPUs this process may use: its affinity mask, capped by a cgroup CPU quota."""
    n = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    try:
        quota, period = Path("/sys/fs/cgroup/cpu.max").read_text().split()[:2]
        if quota != "max":
            n = min(n or 1, max(1, math.ceil(int(quota) / int(period))))
    except (OSError, ValueError):
        pass
    return max(1, n or 1)


def resolve_backend(backend: str | None = None) -> Backend:
    """The backend to use (see the module docstring); ConfigError for an unknown name."""
    if backend is None:
        backend = "ray" if raycluster.in_worker() else os.environ.get(BACKEND_ENV) or "local"
    return choice("pool backend", backend, BACKENDS)  # type: ignore[return-value]


class EpisodePool(abc.ABC):
    """Submit items, collect them as they finish; use as a context manager."""

    backend: Backend
    workers: int

    def __init__(self) -> None:
        self._tickets = itertools.count()
        self.outstanding = 0
        self.busy_s = 0.0
        """Worker-seconds spent in items so far (`Done.seconds` summed)."""
        self.cpu_s = 0.0

    def submit(self, fn: Callable[[Any, Any], Any], item: Any) -> int:
        """Queue `fn(state, item)`; returns its ticket. Never blocks on the work."""
        ticket = next(self._tickets)
        self.outstanding += 1
        self._submit(ticket, fn, item)
        return ticket

    def next_done(self) -> Done:
        """Block until a submitted item finishes; ConfigError if none is outstanding."""
        if self.outstanding == 0:
            raise ConfigError("next_done() with no submitted item outstanding")
        done = self._next()
        self.outstanding -= 1
        self.busy_s += done.seconds
        self.cpu_s += done.cpu_s
        return done

    @abc.abstractmethod
    def _submit(self, ticket: int, fn: Callable[[Any, Any], Any], item: Any) -> None: ...

    @abc.abstractmethod
    def _next(self) -> Done: ...

    @abc.abstractmethod
    def close(self) -> None:
        """Stop the workers; items still running are abandoned."""

    def map(
        self,
        fn: Callable[[Any, Any], Any],
        items: Iterable[Any],
        on_done: Callable[[int, Any], None] | None = None,
    ) -> list[Any]:
        """`[fn(state, item) for item in items]` in item order; `on_done(index, value)` as
        each finishes (in completion order). Raises the first error an item raised."""
        index = {self.submit(fn, item): i for i, item in enumerate(items)}
        out: list[Any] = [None] * len(index)
        for _ in range(len(index)):
            done = self.next_done()
            out[index[done.ticket]] = done.result()
            if on_done is not None:
                on_done(index[done.ticket], done.value)
        return out

    def __enter__(self) -> EpisodePool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_pool(
    init: Callable[..., Any],
    initargs: tuple = (),
    *,
    workers: int | None = None,
    backend: str | None = None,
    items: int | None = None,
) -> EpisodePool:
    """A pool whose workers each hold `init(*initargs)`; see the module docstring.

    `workers` is how many items run at once (default: the backend's CPUs), capped by
    `items`, the number of items when it is known."""
    kind = resolve_backend(backend)
    if workers is not None:
        check_int("workers", workers, lo=1, hi=MAX_WORKERS)
    if kind == "ray":
        from dexforce_core.ray_pool import RayPool

        return RayPool(init, initargs, workers, items)
    n = min(workers or local_cpus(), items or MAX_WORKERS)
    if n == 1:
        return InlinePool(init, initargs)
    return ForkPool(init, initargs, n)


class InlinePool(EpisodePool):
    """One worker: the calling process itself; items run when their results are asked for."""

    backend: Backend = "local"
    workers = 1

    def __init__(self, init: Callable[..., Any], initargs: tuple) -> None:
        super().__init__()
        self._state = init(*initargs)
        self._queue: collections.deque[tuple[int, Callable, Any]] = collections.deque()

    def _submit(self, ticket: int, fn: Callable[[Any, Any], Any], item: Any) -> None:
        self._queue.append((ticket, fn, item))

    def _next(self) -> Done:
        ticket, fn, item = self._queue.popleft()
        return run_timed(ticket, fn, self._state, item)

    def close(self) -> None:
        self._queue.clear()
        self.outstanding = 0


@dataclass(eq=False)
class _Proc:
    process: Any
    conn: connection.Connection
    ticket: int | None = None  # the item it runs now


class ForkPool(EpisodePool):
    """N worker processes on this machine, each sent one item at a time over its pipe."""

    backend: Backend = "local"

    def __init__(self, init: Callable[..., Any], initargs: tuple, workers: int) -> None:
        super().__init__()
        self.workers = workers
        self._forks = sys.platform == "linux"
        self._ctx: Any = get_context("fork" if self._forks else "spawn")
        self._init, self._initargs = init, initargs
        self._procs: list[_Proc] = []
        self._pending: collections.deque[tuple[int, Callable, Any]] = collections.deque()
        self._done: collections.deque[Done] = collections.deque()
        for _ in range(workers):
            self._procs.append(self._start())

    def _start(self) -> _Proc:
        parent, child = self._ctx.Pipe(duplex=True)
        # A forked child inherits the parent's ends of every pipe and closes them, so
        # that EOF on its own pipe means the caller is gone (a spawned one has none).
        inherited = [parent, *(p.conn for p in self._procs)] if self._forks else []
        process = self._ctx.Process(
            target=_worker_main,
            args=(child, inherited, self._init, self._initargs),
            name="dexforce-pool",
            daemon=True,
        )
        process.start()
        child.close()
        return _Proc(process, parent)

    def _submit(self, ticket: int, fn: Callable[[Any, Any], Any], item: Any) -> None:
        self._pending.append((ticket, fn, item))
        self._dispatch()

    def _dispatch(self) -> None:
        for proc in self._procs:
            if proc.ticket is None and self._pending:
                ticket, fn, item = self._pending.popleft()
                proc.ticket = ticket
                with contextlib.suppress(OSError):  # if it died, its sentinel tells next_done
                    proc.conn.send((ticket, fn, item))

    def _next(self) -> Done:
        while not self._done:
            busy = [p for p in self._procs if p.ticket is not None]
            waitables: list[Any] = [p.conn for p in busy] + [p.process.sentinel for p in busy]
            ready = set(connection.wait(waitables))
            for proc in busy:
                if proc.conn in ready or proc.process.sentinel in ready:
                    self._collect(proc)
            self._dispatch()
        return self._done.popleft()

    def _collect(self, proc: _Proc) -> None:
        ticket = -1 if proc.ticket is None else proc.ticket  # only busy workers are waited on
        try:
            self._done.append(proc.conn.recv())
            proc.ticket = None
            return
        except (EOFError, OSError):
            pass
        proc.process.join(timeout=5)
        code = proc.process.exitcode
        self._done.append(Done(ticket, error=WorkerCrashedError(_crash_text(code))))
        proc.conn.close()
        self._procs[self._procs.index(proc)] = self._start()

    def close(self) -> None:
        for proc in self._procs:
            if proc.ticket is None:
                with contextlib.suppress(OSError):
                    proc.conn.send(None)
            else:
                proc.process.terminate()  # abandoned work (e.g. a speculative sweep trial)
        for proc in self._procs:
            proc.process.join(timeout=5)
            if proc.process.is_alive():
                proc.process.kill()
                proc.process.join(timeout=5)
            proc.conn.close()
        self._procs, self.outstanding = [], 0
        self._pending.clear()


def _crash_text(code: int | None) -> str:
    if code is not None and code < 0:
        return f"worker crashed: a pool worker was killed by signal {-code}"
    return f"worker crashed: a pool worker exited with code {code} before reporting its item"


def _worker_main(
    conn: connection.Connection,
    inherited: list[connection.Connection],
    init: Callable[..., Any],
    initargs: tuple,
) -> None:
    """A pool process: build the state once, then answer (ticket, fn, item) until None.

    A failing initialiser fails every item sent to this worker with its error.
    """
    for c in inherited:
        c.close()
    state, init_error = None, None
    try:
        state = init(*initargs)
    except Exception as exc:
        log.exception("pool worker initialiser failed")
        init_error = exc
    for ticket, fn, item in _requests(conn):
        if init_error is not None:
            _send(conn, Done(ticket, error=init_error))
        else:
            _send(conn, run_timed(ticket, fn, state, item))


def _requests(conn: connection.Connection) -> Iterator[tuple[int, Callable, Any]]:
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        yield message


def run_timed(ticket: int, fn: Callable[[Any, Any], Any], state: Any, item: Any) -> Done:
    """`fn(state, item)` as a `Done`, with its wall and CPU time."""
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        value, error = fn(state, item), None
    except Exception as exc:
        value, error = None, exc
    return Done(ticket, value, error, time.perf_counter() - t0, time.process_time() - c0)


def _send(conn: connection.Connection, done: Done) -> None:
    try:
        conn.send(done)
    except Exception as exc:  # an unpicklable result or error: say what it was
        what = "result" if done.error is None else f"{type(done.error).__name__}: {done.error}"
        conn.send(Done(done.ticket, error=DexForceError(f"cannot send {what} back ({exc})")))


def new_token() -> str:
    """A fresh id for one pool's worker state (Ray workers cache states by it)."""
    return uuid.uuid4().hex
