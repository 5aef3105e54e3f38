"""Live teaching: pick a task and seed, reset, drag the fingertip goals, record, run the script.

"Record demo" is the one-click way to a whole demo (`LiveSession.record_demo`: reset,
record, run the script, stop once it settled); the studio then loads the new demo.
Recording by hand from a state already in contact is flagged in the status line.

Every sim command goes through the server's `LiveSession` (its thread owns the MjData),
the same commands the REST routes use. One transform gizmo per active finger sits on
that finger's fingertip goal: dragging it moves the goal
(`LiveSession.set_operator_goals`), the operator's grip spring pulls the finger after
it, and the live force arrows and targets follow. Drag events only record the newest
goal (on the event loop, in order); the frame thread sends it once per frame
(`flush_goals`), so a fast drag never queues stale goals. While the scripted operator
runs (`LiveSession.run_script`), or right after a reset, the gizmos follow the session's
goals (`LiveSnapshot.operator_goals`). The status line names the last recording and
the outcome it was labelled with.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import numpy as np
import viser

from dexforce_core.errors import DexForceError
from dexforce_core.tasks import task_names
from server.live import LiveSession
from server.live_types import LiveSnapshot
from server.schemas import LiveResetIn
from studio_ui.fields import CheckedField, field_adapter

log = logging.getLogger(__name__)

GIZMO_SCALE = 0.05
LIVE_BUFFER = 1200  # snapshots kept for the rolling chart (~20 s at 60 per s)


class LivePanel:
    """Live-teaching controls and the drag gizmos; see the module docstring. The panel
    reaches the sim only through `live` (the session's command queue and snapshots)."""

    def __init__(
        self,
        server: viser.ViserServer,
        live: LiveSession,
        on_activate: Callable[[], None],
    ) -> None:
        self.server, self.live = server, live
        self._on_activate = on_activate
        gui = server.gui
        tasks = task_names() or ("none",)
        first = "slide_cube" if "slide_cube" in tasks else tasks[0]
        self.task = gui.add_dropdown("Task", tasks, initial_value=first)
        self.seed = CheckedField(server, "Seed", 0, field_adapter(LiveResetIn, "seed"))
        self.demo_button = gui.add_button(
            "Record demo", icon=viser.Icon.PLAYER_RECORD,
            hint="reset, record the scripted operator, stop when it has settled",
        )  # fmt: skip
        self.reset_button = gui.add_button("Reset", icon=viser.Icon.REPEAT)
        self.run_buttons = gui.add_button_group("Sim", ("▶ run", "pause"))
        self.record_buttons = gui.add_button_group("Recording", ("● record", "■ stop"))
        self.script_button = gui.add_button("Run scripted operator", icon=viser.Icon.HAND_MOVE)
        self.status = gui.add_markdown("Not started: pick a task and seed, then Reset.")
        gui.add_markdown("Drag a fingertip's gizmo to move its goal; the finger follows.")
        self.gizmos: dict[str, viser.TransformControlsHandle] = {}
        self._goals: dict[str, np.ndarray] = {}
        self._pending = False
        self._dragging: set[str] = set()
        self._lock = threading.Lock()
        self._follow = True
        self._fingers: tuple[str, ...] = ()
        self.history: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._wire()
        if not live.available:
            self.status.content = "Live teaching is unavailable: no task simulation is installed."

    # -- commands (GUI threads) --------------------------------------------------------

    def reset(self, task: str | None = None, seed: int | None = None) -> LiveSnapshot:
        task = task or str(self.task.value)
        seed = int(self.seed.value() if seed is None else seed)
        snap = self.live.reset(task, seed)
        goals = snap.operator_goals or {}
        with self._lock:
            self._goals = {f: g.copy() for f, g in goals.items()}
            self._pending, self._follow = False, True
            self.history.clear()
        self._on_activate()
        return snap

    def record_demo(self) -> LiveSnapshot:
        """Record a whole scripted demo of the chosen task and seed (returns at once)."""
        task, seed = str(self.task.value), int(self.seed.value())
        with self._lock:
            self._pending, self._follow = False, True
            self.history.clear()
        snap = self.live.record_demo(task, seed)
        self._on_activate()
        return snap

    def run_script(self) -> None:
        if self.live.snapshot().task is None:
            self.reset()
        with self._lock:
            self._pending, self._follow = False, True
        self.live.run_script()
        self._on_activate()

    def start_recording(self) -> None:
        if self.live.snapshot().task is None:
            self.reset()
        self.live.start_recording()
        self.live.play()
        self._on_activate()

    def stop_recording(self) -> None:
        """Finish the recording, labelled with the outcome the task judges now (the
        studio loads it when the session's snapshot shows it)."""
        self.live.stop_recording()
        self._on_activate()  # redraw the status line even while paused

    # -- drawn by the frame thread -----------------------------------------------------

    def flush_goals(self) -> None:
        """Send the newest dragged goals to the live session (frame thread)."""
        with self._lock:
            if not self._pending:
                return
            goals = {f: g.tolist() for f, g in self._goals.items()}
            self._pending = False
        try:
            self.live.set_operator_goals(goals)
        except DexForceError as exc:
            log.warning("operator goals not applied: %s", exc)

    def show(self, snap: LiveSnapshot) -> None:
        """Place the gizmos and remember the forces (inside the frame's atomic block)."""
        self._use_fingers(snap.fingers)
        frame, goals = snap.frame, snap.operator_goals
        if frame is None or goals is None:
            return
        self.history.append((snap.sim_time, np.linalg.norm(frame.f, axis=-1), frame.contact.copy()))
        del self.history[:-LIVE_BUFFER]
        for f in snap.fingers:
            gizmo = self.gizmos[f]
            gizmo.visible = True
            # Decided under the lock: a drag that ends while this frame is drawn must not
            # have its goal overwritten by the snapshot's older one.
            with self._lock:
                follow = (self._follow or snap.script_running) and f not in self._dragging
                if follow:
                    self._goals[f] = goals[f].copy()
            if follow:
                gizmo.position = goals[f]

    def status_text(self, snap: LiveSnapshot) -> str:
        if snap.error:
            return f"⚠ stopped: {snap.error}"
        state = "running" if snap.playing else "paused"
        parts = [f"{snap.task} seed {snap.seed}", state]
        if snap.script_running:
            parts.append("scripted operator")
        last = snap.last_recording
        if snap.recording_id:
            what = "demo" if snap.demo_running else ""
            parts.append(f"● recording {what} {snap.recording_id} ({snap.frames_recorded} frames)")
        elif last is not None:
            parts.append(f"recorded {last.path.stem}: {last.label} ({last.reason})")
        text = " · ".join(parts)
        return f"{text}  \n⚠ {snap.warning}" if snap.warning else text

    def hide(self) -> None:
        for gizmo in self.gizmos.values():
            gizmo.visible = False

    def chart_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t (N,), |f| (N, n), contact (N, n)) of the kept snapshots."""
        rows = list(self.history)
        n = len(self._fingers)
        if not rows:
            return np.zeros(0), np.zeros((0, n)), np.zeros((0, n), dtype=bool)
        return (
            np.array([r[0] for r in rows]),
            np.stack([r[1] for r in rows]),
            np.stack([r[2] for r in rows]),
        )

    # -- internals ---------------------------------------------------------------------

    def _use_fingers(self, fingers: tuple[str, ...]) -> None:
        if fingers == self._fingers:
            return
        for gizmo in self.gizmos.values():
            gizmo.remove()
        self.gizmos = {}
        for f in fingers:
            gizmo = self.server.scene.add_transform_controls(
                f"/live/operator/{f}", scale=GIZMO_SCALE, disable_rotations=True, depth_test=False
            )
            gizmo.on_update(self._on_drag_event(f))
            self.gizmos[f] = gizmo
        self._fingers = fingers
        self.history.clear()

    def _on_drag_event(self, finger: str):
        async def on_drag(event) -> None:  # on the event loop: in order, never blocks
            with self._lock:
                if event.phase == "start":
                    self._dragging.add(finger)
                elif event.phase == "end":
                    self._dragging.discard(finger)
                self._goals[finger] = np.array(event.target.position, dtype=np.float64)
                self._pending, self._follow = True, False

        return on_drag

    def _wire(self) -> None:
        def guarded(action: Callable[[], object]) -> Callable[[object], None]:
            def run(_event) -> None:
                try:
                    action()
                except DexForceError as exc:
                    self.status.content = f"⚠ {exc}"

            return run

        self.reset_button.on_click(guarded(self.reset))
        self.demo_button.on_click(guarded(self.record_demo))
        self.script_button.on_click(guarded(self.run_script))
        run_actions = {"▶ run": self._play, "pause": self.live.pause}
        rec_actions = {"● record": self.start_recording, "■ stop": self.stop_recording}

        @self.run_buttons.on_click
        def _(event) -> None:
            guarded(run_actions[event.target.value])(event)

        @self.record_buttons.on_click
        def _(event) -> None:
            guarded(rec_actions[event.target.value])(event)

    def _play(self) -> None:
        if self.live.snapshot().task is None:
            self.reset()
        self.live.play()
        self._on_activate()
