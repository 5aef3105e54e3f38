"""`LiveSession`: one thread owns the live simulation; others send commands, read snapshots.

Threading contract (DESIGN.md, Concurrency): only the session thread touches the
adapter's `MjData`. REST routes and UI callbacks call the public methods, which put a
command on a queue and wait for the thread to run it (errors are re-raised in the
caller); readers take `snapshot()` (an immutable copy, swapped atomically) or block in
`wait_snapshot(after_version)` for the next one. While playing, the thread paces
`adapter.step()` to wall-clock time; while recording, it writes a frame to a
`RecordingWriter` every 1/rate_hz s of sim time (kinesthetic recordings in
`<data_dir>/<task>/live-<time>-<hex>.mcap`; a crash leaves a `.partial` that start-up
salvages).

The task-simulation binding is the `LiveAdapter` protocol below, kept narrow so the task
suite can provide it (`dexforce_core.tasks` + the operator model):
- `reset(task, seed)`: build or reset the scene for `task`, initial configuration from
  `seed`; afterwards `model`, `data`, `fingers`, `joint_names`, `control_dt` describe it.
  Raise ConfigError/NotFoundError for unknown tasks or bad seeds.
- `set_operator_points(points)`: (n_fingers, 3) m, world: where the simulated
  operator's hand points should go (what the UI's drag handles send).
- `step()`: advance the sim by `control_dt` s (controller + operator + physics);
  raise SimulationDivergedError when it diverges.
- `frame()`: the current state as a recording `Frame` (sensed x_o, f, moments, joints,
  operator points, object poses).
- `meta()`: the `RecordingMeta` of a kinesthetic recording of the current scene
  (task, seed, stage "kinesthetic", fingers, rates, gains); `scene_xml()`: the MJCF.
- optional `request_script()`: make the task's scripted operator drive the operator
  points from the next step (`LiveSession.run_script`); `set_operator_points` ends it.
`server.live_task.TaskLiveAdapter` implements it for the task suite.
Until an adapter factory is given to the session, every command raises
`LiveUnavailableError` (REST: 409).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import mujoco
import numpy as np

from dexforce_core.errors import ConfigError, DexForceError
from dexforce_core.recording import Frame, RecordingMeta, RecordingWriter
from dexforce_core.validate import finite_array
from server.paths import check_name, recording_path

log = logging.getLogger(__name__)

MAX_LAG_S = 0.25
"""When the sim falls further behind wall time than this, the debt is dropped."""


class LiveUnavailableError(DexForceError):
    """No live simulation can run (no adapter installed, or the session is stopped)."""


class LiveAdapter(Protocol):
    """The task-simulation binding; see the module docstring."""

    # Read-only members: plain attributes and properties both satisfy them.
    @property
    def model(self) -> mujoco.MjModel: ...
    @property
    def data(self) -> mujoco.MjData: ...
    @property
    def fingers(self) -> tuple[str, ...]: ...
    @property
    def joint_names(self) -> tuple[str, ...]: ...
    @property
    def control_dt(self) -> float: ...

    def reset(self, task: str, seed: int) -> None: ...
    def set_operator_points(self, points: np.ndarray) -> None: ...
    def step(self) -> None: ...
    def frame(self) -> Frame: ...
    def meta(self) -> RecordingMeta: ...
    def scene_xml(self) -> str | None: ...


@dataclass(frozen=True)
class LiveSnapshot:
    """What readers see; arrays are copies. `model` is shared and must not be modified."""

    version: int = 0
    available: bool = False
    task: str | None = None
    seed: int | None = None
    fingers: tuple[str, ...] = ()
    sim_time: float = 0.0
    playing: bool = False
    recording_id: str | None = None
    frames_recorded: int = 0
    qpos: np.ndarray | None = None
    frame: Frame | None = None
    model: mujoco.MjModel | None = field(default=None, repr=False)
    error: str | None = None


class LiveSession:
    """The live simulation; see the module docstring."""

    def __init__(
        self,
        adapter_factory: Callable[[], LiveAdapter] | None,
        data_dir: Path,
        rate_hz: float = 30.0,
        command_timeout_s: float = 30.0,
    ) -> None:
        self._factory = adapter_factory
        self._adapter: LiveAdapter | None = None
        self.data_dir = Path(data_dir)
        self.rate_hz = rate_hz
        self._timeout = command_timeout_s
        self._commands: queue.Queue[tuple[Callable[..., Any], tuple, Future] | None] = queue.Queue()
        self._cond = threading.Condition()
        self._snapshot = LiveSnapshot(available=adapter_factory is not None)
        self._thread: threading.Thread | None = None
        self._playing = False
        self._next_tick = 0.0
        self._writer: RecordingWriter | None = None
        self._next_record_t = 0.0
        self._error: str | None = None
        self._meta: RecordingMeta | None = None

    @property
    def available(self) -> bool:
        return self._factory is not None

    # -- lifecycle (any thread) --------------------------------------------------------

    def start(self) -> None:
        if self._thread is None and self.available:
            self._thread = threading.Thread(target=self._run, name="live-session", daemon=True)
            self._thread.start()

    def stop(self) -> None:
        """Finish any recording and end the thread."""
        if self._thread is None:
            return
        self._commands.put(None)
        self._thread.join(timeout=10)
        self._thread = None

    # -- commands (any thread; run by the session thread) ------------------------------

    def reset(self, task: str, seed: int = 0) -> LiveSnapshot:
        """Load `task` from initial configuration `seed` (paused); ends a recording first."""
        return self._call(self._do_reset, task, seed)

    def play(self) -> LiveSnapshot:
        return self._call(self._do_play, True)

    def pause(self) -> LiveSnapshot:
        return self._call(self._do_play, False)

    def step(self, n: int = 1) -> LiveSnapshot:
        """Advance `n` control steps now (1-1000), as fast as possible; pauses first."""
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 1000:
            raise ConfigError(f"n must be an integer in [1, 1000], got {n!r}")
        return self._call(self._do_step, n)

    def set_operator_points(self, points: dict[str, Any]) -> LiveSnapshot:
        """Operator hand points by finger name, each (3,) m world; every active finger."""
        return self._call(self._do_operator, points)

    def run_script(self) -> LiveSnapshot:
        """Let the task's scripted operator drive the fingers, and play."""
        return self._call(self._do_run_script)

    def start_recording(self) -> LiveSnapshot:
        return self._call(self._do_start_recording)

    def stop_recording(self, success: str | None = None) -> Path:
        """Finish the recording; returns its path."""
        return self._call(self._do_stop_recording, success)

    # -- readers (any thread) ----------------------------------------------------------

    def snapshot(self) -> LiveSnapshot:
        return self._snapshot

    def wait_snapshot(self, after_version: int, timeout: float | None = None) -> LiveSnapshot:
        """The first snapshot newer than `after_version` (or the current one on timeout)."""
        with self._cond:
            self._cond.wait_for(lambda: self._snapshot.version > after_version, timeout)
            return self._snapshot

    # -- the session thread ------------------------------------------------------------

    def _call(self, fn: Callable[..., Any], *args: Any) -> Any:
        if not self.available:
            raise LiveUnavailableError(
                "live session unavailable: no task-simulation adapter is installed"
            )
        if self._thread is None or not self._thread.is_alive():
            raise LiveUnavailableError("live session unavailable: the session is not running")
        future: Future = Future()
        self._commands.put((fn, args, future))
        return future.result(timeout=self._timeout)

    def _run(self) -> None:
        try:
            while self._serve_command():
                if self._playing and time.perf_counter() >= self._next_tick:
                    self._tick()
        finally:
            if self._writer is not None:
                self._finish_recording(None)

    def _serve_command(self) -> bool:
        """Run the next command if one comes before the next tick is due; False on stop."""
        try:
            item = self._commands.get(timeout=self._wait_s())
        except queue.Empty:
            return True
        if item is None:
            return False
        self._execute(*item)
        return True

    def _wait_s(self) -> float:
        if not self._playing:
            return 0.1
        return max(0.0, self._next_tick - time.perf_counter())

    def _execute(self, fn: Callable[..., Any], args: tuple, future: Future) -> None:
        if not future.set_running_or_notify_cancel():
            return
        try:
            future.set_result(fn(*args))
        except BaseException as exc:  # the caller gets the error; the thread lives on
            future.set_exception(exc)

    def _tick(self) -> None:
        adapter = self._require_adapter()
        try:
            self._advance(adapter)
        except Exception as exc:  # divergence or an adapter bug: stop playing, say why
            log.exception("live simulation stopped")
            self._playing = False
            self._error = f"{type(exc).__name__}: {exc}"
            if self._writer is not None:
                self._finish_recording("failure")
        self._next_tick += adapter.control_dt
        lag = time.perf_counter() - self._next_tick
        if lag > MAX_LAG_S:
            self._next_tick += lag
        self._publish()

    def _advance(self, adapter: LiveAdapter) -> None:
        adapter.step()
        if self._writer is not None and adapter.data.time + 1e-9 >= self._next_record_t:
            self._writer.write(adapter.frame())
            self._next_record_t += 1.0 / self.rate_hz

    def _require_adapter(self) -> LiveAdapter:
        if self._adapter is None:
            raise LiveUnavailableError("no task loaded: reset with a task and seed first")
        return self._adapter

    def _publish(self) -> LiveSnapshot:
        a = self._adapter
        meta = self._meta
        snap = LiveSnapshot(
            version=self._snapshot.version + 1,
            available=True,
            task=None if meta is None else meta.task,
            seed=None if meta is None else meta.seed,
            fingers=() if a is None else tuple(a.fingers),
            sim_time=0.0 if a is None else float(a.data.time),
            playing=self._playing,
            recording_id=None if self._writer is None else self._writer.path.stem,
            frames_recorded=0 if self._writer is None else self._writer.n_frames,
            qpos=None if a is None else a.data.qpos.copy(),
            frame=None if a is None else a.frame(),
            model=None if a is None else a.model,
            error=self._error,
        )
        with self._cond:
            self._snapshot = snap
            self._cond.notify_all()
        return snap

    # -- command bodies (session thread only) ------------------------------------------

    def _do_reset(self, task: str, seed: int) -> LiveSnapshot:
        check_name("task", task)
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**31:
            raise ConfigError(f"seed must be an integer in [0, 2**31), got {seed!r}")
        if self._writer is not None:
            self._finish_recording(None)
        if self._adapter is None and self._factory is not None:
            self._adapter = self._factory()
        adapter = self._require_adapter()
        adapter.reset(task, seed)
        self._meta = adapter.meta()
        self._playing, self._error = False, None
        return self._publish()

    def _do_play(self, playing: bool) -> LiveSnapshot:
        self._require_adapter()
        if playing and not self._playing:
            self._next_tick = time.perf_counter()
        self._playing = playing
        return self._publish()

    def _do_step(self, n: int) -> LiveSnapshot:
        adapter = self._require_adapter()
        self._playing = False
        for _ in range(n):
            self._advance(adapter)
        return self._publish()

    def _do_operator(self, points: dict[str, Any]) -> LiveSnapshot:
        adapter = self._require_adapter()
        if not isinstance(points, dict) or set(points) != set(adapter.fingers):
            raise ConfigError(
                f"operator points are needed for exactly the fingers {', '.join(adapter.fingers)}"
            )
        stacked = finite_array(
            "operator points (m)", [points[f] for f in adapter.fingers], (len(adapter.fingers), 3)
        )
        adapter.set_operator_points(stacked)
        return self._publish()

    def _do_run_script(self) -> LiveSnapshot:
        adapter = self._require_adapter()
        request = getattr(adapter, "request_script", None)
        if request is None:
            raise ConfigError("this live simulation has no scripted operator")
        request()
        return self._do_play(True)

    def _do_start_recording(self) -> LiveSnapshot:
        adapter = self._require_adapter()
        if self._writer is not None:
            raise ConfigError(f"already recording {self._writer.path.stem}")
        meta = adapter.meta()
        rec_id = f"live-{time.strftime('%Y%m%d-%H%M%S')}-{uuid.uuid4().hex[:6]}"
        path = recording_path(self.data_dir, meta.task, rec_id)
        path.parent.mkdir(parents=True, exist_ok=True)
        writer = RecordingWriter(
            path, meta, joint_names=adapter.joint_names, scene_xml=adapter.scene_xml()
        )
        writer.write(adapter.frame())
        self._writer = writer
        self._next_record_t = float(adapter.data.time) + 1.0 / self.rate_hz
        return self._publish()

    def _do_stop_recording(self, success: str | None) -> Path:
        if self._writer is None:
            raise ConfigError("not recording")
        path = self._finish_recording(success)
        self._publish()
        return path

    def _finish_recording(self, success: str | None) -> Path:
        writer, self._writer = self._writer, None
        if writer is None:
            raise ConfigError("not recording")
        try:
            return writer.finish(success=success)
        except BaseException:
            writer.abort(keep=True)  # leave the partial for salvage
            raise
