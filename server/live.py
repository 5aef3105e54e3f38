"""`LiveSession`: one thread owns the live simulation; others send commands, read snapshots.

Threading contract: only the session thread touches the adapter's `MjData`. REST
routes and UI callbacks call the public methods, which put a command on a queue and
wait for the thread to run it (errors are re-raised in the caller); readers take
`snapshot()` (an immutable copy, swapped atomically) or block in
`wait_snapshot(after_version)` for the next one. While playing, the thread paces
`adapter.step()` to wall-clock time; while recording, it writes a frame to a
`RecordingWriter` every 1/rate_hz s of sim time (kinesthetic recordings in
`<data_dir>/<task>/<id>.mcap`, ids from `recording.paths.new_id`; a crash leaves a
`.partial` that start-up salvages).

The simulation it drives is a `LiveAdapter` (`server.live_types`, with `LiveSnapshot`
and `LiveRecording`); `server.live_task.TaskLiveAdapter` is the task suite's.

`record_demo(task, seed)` is the one-step way to a demo: reset, start recording, run
the script, and stop (labelled by the task, then pause) once `demo_s` of sim time has
passed and the script has ended. A recording whose first frame is already in contact
(|f| > 0.55 N: the press began before it) is flagged: `LiveSnapshot.warning`, and
`extra["starts_in_contact"]` (the fingers) in its metadata.

Until an adapter factory is given to the session, every command raises
`LiveUnavailableError` (REST: 409).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from dexforce_core.errors import ConfigError, DexForceError
from dexforce_core.hand import in_contact
from dexforce_core.kinds import OUTCOMES, OutcomeLabel
from dexforce_core.recording import RecordingMeta, RecordingWriter
from dexforce_core.recording.paths import new_id
from dexforce_core.validate import check_int, choice, finite_array
from server.live_types import LiveAdapter, LiveRecording, LiveSnapshot, LiveUnavailableError
from server.paths import check_name, recording_path

log = logging.getLogger(__name__)

MAX_LAG_S = 0.25
"""When the sim falls further behind wall time than this, the debt is dropped."""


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
        self._error: str | None = None  # the simulation stopped
        self._recording_error: str | None = None  # the last recording ended badly
        self._meta: RecordingMeta | None = None
        self._last_recording: LiveRecording | None = None
        self._warning: str | None = None
        self._demo_until: float | None = None  # sim time a record_demo stops at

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
        check_int("n", n, lo=1, hi=1000)
        return self._call(self._do_step, n)

    def set_operator_goals(self, goals: dict[str, Any]) -> LiveSnapshot:
        """Fingertip goals by finger name, each (3,) m world, for every active finger.

        Ends a running script. Raises ConfigError for missing/extra fingers or bad values."""
        return self._call(self._do_operator, goals)

    def run_script(self) -> LiveSnapshot:
        """Let the task's scripted operator drive the fingertip goals from now, and play.

        Raises ConfigError when the adapter has no scripted operator."""
        return self._call(self._do_run_script)

    def start_recording(self) -> LiveSnapshot:
        """Record from now; flagged (`warning`) when the first frame is in contact."""
        return self._call(self._do_start_recording)

    def record_demo(self, task: str, seed: int = 0) -> LiveSnapshot:
        """Reset `task` at `seed`, record the scripted operator's demo and stop once it
        has settled (see the module docstring). Returns at once, playing; the finished
        recording is then `snapshot().last_recording`. ConfigError without a script."""
        return self._call(self._do_record_demo, task, seed)

    def stop_recording(self, success: OutcomeLabel | None = None) -> LiveRecording:
        """Finish the recording, labelled `success` (one of OUTCOMES) if given, else with
        the outcome the task judges now. Raises ConfigError (not recording, bad label)."""
        if success is not None:
            choice("success label", success, OUTCOMES)  # a bad label keeps the recording open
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
                self._end_recording(None)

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
                self._end_recording(("failure", f"live simulation stopped: {self._error}"))
        self._next_tick += adapter.control_dt
        lag = time.perf_counter() - self._next_tick
        if lag > MAX_LAG_S:
            self._next_tick += lag
        self._publish()

    def _advance(self, adapter: LiveAdapter) -> None:
        adapter.step()
        writer = self._writer
        if writer is not None and adapter.data.time + 1e-9 >= self._next_record_t:
            try:
                writer.write(adapter.frame())
            except DexForceError as exc:  # a full disk ends the recording, not the session
                log.error("recording stopped: %s", exc)
                writer.abort(keep=True)  # never raises; the partial is salvaged at the next start
                self._writer, self._playing, self._demo_until = None, False, None
                self._recording_error = f"recording stopped: {exc}"
                return
            self._next_record_t += 1.0 / self.rate_hz
        until = self._demo_until
        due = until is not None and adapter.data.time + 1e-9 >= until
        if due and self._writer is not None and not getattr(adapter, "script_running", False):
            self._end_recording(None)  # a record_demo has settled
            self._playing = False

    def _end_recording(self, outcome: tuple[OutcomeLabel, str] | None) -> None:
        """`_finish_recording` where no caller waits for the error (a tick, shutdown)."""
        try:
            self._finish_recording(outcome)
        except DexForceError as exc:
            log.error("the recording could not be finished: %s", exc)
            self._recording_error = f"the recording could not be finished: {exc}"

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
            script_running=a is not None and bool(getattr(a, "script_running", False)),
            qpos=None if a is None else a.data.qpos.copy(),
            frame=None if a is None else a.frame(),
            operator_goals=None if a is None else _goals_by_finger(a),
            model=None if a is None else a.model,
            error=self._error or self._recording_error,
            last_recording=self._last_recording,
            warning=self._warning if self._writer is not None else None,
            demo_running=self._demo_until is not None,
            meta=meta,
        )
        with self._cond:
            self._snapshot = snap
            self._cond.notify_all()
        return snap

    # -- command bodies (session thread only) ------------------------------------------

    def _do_reset(self, task: str, seed: int) -> LiveSnapshot:
        check_name("task", task)
        check_int("seed", seed, lo=0, hi=2**31 - 1)
        if self._writer is not None:
            self._end_recording(None)
        if self._adapter is None and self._factory is not None:
            self._adapter = self._factory()
        adapter = self._require_adapter()
        adapter.reset(task, seed)
        self._meta = adapter.meta()
        self._playing, self._error, self._recording_error = False, None, None
        self._demo_until = None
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

    def _do_operator(self, goals: dict[str, Any]) -> LiveSnapshot:
        adapter = self._require_adapter()
        fingers = adapter.fingers
        if not isinstance(goals, dict) or set(goals) != set(fingers):
            raise ConfigError(
                f"fingertip goals are needed for exactly the fingers {', '.join(fingers)}"
            )
        stacked = finite_array(
            "fingertip goals (m)", [goals[f] for f in fingers], (len(fingers), 3)
        )
        adapter.set_operator_goals(stacked)
        return self._publish()

    def _do_run_script(self) -> LiveSnapshot:
        adapter = self._require_adapter()
        start = getattr(adapter, "start_script", None)
        if start is None:
            raise ConfigError("this live simulation has no scripted operator")
        start()
        return self._do_play(True)

    def _do_start_recording(self) -> LiveSnapshot:
        adapter = self._require_adapter()
        if self._writer is not None:
            raise ConfigError(f"already recording {self._writer.path.stem}")
        meta, frame = adapter.meta(), adapter.frame()
        pressing = [f for f, c in zip(adapter.fingers, in_contact(frame.f), strict=True) if c]
        self._warning = None
        if pressing:
            peak = float(np.max(np.linalg.norm(frame.f, axis=-1)))
            self._warning = (
                f"recording starts in contact: {', '.join(pressing)} already pressing "
                f"({peak:.2f} N at frame 0); for a whole demo reset first, or use Record demo"
            )
            meta = replace(meta, extra={**meta.extra, "starts_in_contact": pressing})
            log.warning(self._warning)
        path = recording_path(self.data_dir, meta.task, new_id(meta.stage, meta.seed))
        path.parent.mkdir(parents=True, exist_ok=True)
        assets = getattr(adapter, "scene_assets", None)
        writer = RecordingWriter(
            path,
            meta,
            joint_names=adapter.joint_names,
            scene_xml=adapter.scene_xml(),
            scene_assets=None if assets is None else assets(),
        )
        try:
            writer.write(frame)
        except BaseException:
            writer.abort()  # one frame: nothing worth salvaging
            raise
        self._writer, self._recording_error = writer, None
        self._next_record_t = float(adapter.data.time) + 1.0 / self.rate_hz
        return self._publish()

    def _do_record_demo(self, task: str, seed: int) -> LiveSnapshot:
        self._do_reset(task, seed)
        adapter = self._require_adapter()
        start, demo_s = getattr(adapter, "start_script", None), getattr(adapter, "demo_s", None)
        if start is None or demo_s is None:
            raise ConfigError("this live simulation has no scripted operator to record")
        self._do_start_recording()
        start()
        self._demo_until = float(adapter.data.time) + float(demo_s())
        return self._do_play(True)

    def _do_stop_recording(self, success: OutcomeLabel | None) -> LiveRecording:
        if self._writer is None:
            raise ConfigError("not recording")
        try:
            return self._finish_recording(self._judge(success))
        except DexForceError as exc:  # e.g. a full disk: the caller hears it, readers see it
            self._recording_error = f"the recording could not be finished: {exc}"
            raise
        finally:
            self._publish()

    def _judge(self, success: OutcomeLabel | None) -> tuple[OutcomeLabel, str]:
        """(label, reason) of a recording ending now: `success` if given, else the task's."""
        judged = self._require_adapter().outcome()
        if success is None:
            return judged.label, judged.reason
        return success, f"set by hand (the task judged {judged.label}: {judged.reason})"

    def _finish_recording(self, outcome: tuple[OutcomeLabel, str] | None = None) -> LiveRecording:
        """Close the recording labelled `outcome` (label, reason), else as the task judges."""
        writer, self._writer = self._writer, None
        self._demo_until = None
        if writer is None:
            raise ConfigError("not recording")
        try:
            outcome = outcome or self._judge(None)
            path = writer.finish(success=outcome[0], reason=outcome[1])
        except BaseException:
            writer.abort(keep=True)  # leave the partial for salvage
            raise
        self._last_recording = LiveRecording(path, *outcome)
        return self._last_recording


def _goals_by_finger(adapter: LiveAdapter) -> dict[str, np.ndarray]:
    goals = np.array(adapter.operator_goals, dtype=np.float64)  # a copy for the readers
    return dict(zip(adapter.fingers, goals, strict=True))
