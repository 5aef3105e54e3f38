"""`Studio`: the viser page -- panels wired to the server's services, drawn by one thread.

The page has three modes: nothing loaded, a recording (with its companion) on the
timeline, or live teaching. It opens on a ready scene -- the live session reset to
FIRST_TASK (paused) -- under a "start here" line naming the way through the tabs.
GUI callbacks (viser's thread pool or event loop) change
the studio's state under `_lock` and wake the `FrameLoop`; the frame thread alone
draws, once per frame inside one `server.atomic()` block: the scene, the timeline, the
live gizmos and the wrist image. The sim is reached only through `LiveSession`.

Every handle is server-scoped, so all open tabs show the same state, and viser replays
it to a tab that connects or reconnects.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

import viser

from dexforce_core.control import K_F_DEFAULT, force_informed_targets
from dexforce_core.errors import ConfigError, DexForceError, NotFoundError
from server.live_types import LiveRecording, LiveUnavailableError
from server.services import Services
from studio_ui.annotate import AnnotatePanel
from studio_ui.export_panel import ExportPanel
from studio_ui.frame_loop import FrameLoop
from studio_ui.import_panel import ImportPanel
from studio_ui.live_panel import LivePanel
from studio_ui.plot import ForceChart, live_chart
from studio_ui.recommend import RecommendPanel
from studio_ui.recordings import RecordingsPanel
from studio_ui.scene import ScenePanel
from studio_ui.scene_model import SceneModel, scene_key
from studio_ui.timeline import LIVE_WINDOW_S, TimelinePanel
from studio_ui.tracks import Playback, SceneView, Track
from studio_ui.training import TrainingPanel
from studio_ui.tuning import TuningPanel
from studio_ui.wrist import WristPanel

log = logging.getLogger(__name__)

FIRST_TASK = "slide_cube"
START_HERE = (
    "**Start here:** **Live** → *Record demo* → **k_f & Stage 2** → *Run Stage 2* → **Train**"
)


@dataclass(frozen=True)
class StudioCfg:
    """Frame rates of the page.

    Attributes:
        hz: frames per second the frame thread draws at most (viser sends <= ~60).
        chart_hz: how often the chart's cursor and the readout are resent while the
            time moves (the chart is resent whole, ~50 kB).
    """

    hz: float = 60.0
    chart_hz: float = 10.0

    def __post_init__(self) -> None:
        if not (1.0 <= self.hz <= 240.0 and 0.5 <= self.chart_hz <= self.hz):
            raise ConfigError(f"need 1 <= hz <= 240 and 0.5 <= chart_hz <= hz, got {self}")


class Studio:
    """The page on `server` over `services`; call `start()` once, `stop()` at the end."""

    def __init__(
        self,
        server: viser.ViserServer,
        services: Services,
        cfg: StudioCfg | None = None,
    ) -> None:
        self.server, self.services = server, services
        self.cfg = cfg or StudioCfg()
        self._lock = threading.RLock()
        self.mode = "idle"
        self.playback: Playback | None = None
        self.chart: ForceChart | None = None
        self.k_f = K_F_DEFAULT
        self._seek: float | None = None
        self._fresh = self._dirty = False
        self._last_tick = time.perf_counter()
        self._last_chart = 0.0
        self._chart_t: float | None = None  # the time the chart's cursor shows
        self._live_version = -1
        self._live_scene: SceneModel | None = None
        self._live_state: tuple | None = None
        self._seen_recording: LiveRecording | None = None
        self.frames_drawn = 0

        server.gui.set_panel_label("DexForce Studio")
        server.initial_camera.position = (0.24, -0.20, 0.17)  # m: in front, right, above
        # Aimed below the fingertips' workspace, so the contact sits clear of the timeline.
        server.initial_camera.look_at = (0.08, 0.04, -0.02)
        self.scene = ScenePanel(server)
        self._build_panels()
        self.loop = FrameLoop(self._tick, self.cfg.hz, on_exit=self.wrist.close)

    def _build_panels(self) -> None:
        gui, s = self.server.gui, self.services
        self.start_here = gui.add_markdown(START_HERE)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Recordings", viser.Icon.DATABASE):
            self.recordings = RecordingsPanel(
                self.server, s.store, self.load_recording, self._load_failed
            )
            self.export = ExportPanel(self.server, s.jobs, self.recordings.shown)
            self.importer = ImportPanel(self.server, s.store, s.jobs, self.load_recording)
        with tabs.add_tab("Live", viser.Icon.HAND_FINGER):
            self.live = LivePanel(self.server, s.live, self.activate_live)
        with tabs.add_tab("k_f & Stage 2", viser.Icon.ADJUSTMENTS_HORIZONTAL):
            self.tuning = TuningPanel(self.server, s.jobs, self)
            with gui.add_folder("Recommended k_f"):
                self.recommend = RecommendPanel(
                    self.server, s.jobs, s.store.data_dir, self.tuning.set_k_f
                )
        with tabs.add_tab("Annotate", viser.Icon.TAG):
            self.annotate = AnnotatePanel(self.server, s.store, self)
        with tabs.add_tab("Train", viser.Icon.BRAIN):
            self.training = TrainingPanel(self.server, s.jobs, s.store, self.load_recording)
        with tabs.add_tab("View", viser.Icon.EYE):
            self.scene.add_gui(self.wake)
        self.timeline = TimelinePanel(self.server, self)
        self.wrist = WristPanel(self.server)

    def start(self) -> None:
        self.recordings.refresh()
        self.loop.start()
        self._open_ready_scene()

    def _open_ready_scene(self) -> None:
        """Show FIRST_TASK's hand and object (live, paused) instead of an empty canvas."""
        if not self.services.live.available or FIRST_TASK not in self.live.task.options:
            return
        try:
            self.live.reset(FIRST_TASK, 0)
        except DexForceError as exc:
            log.warning("no ready scene: %s", exc)

    def stop(self) -> None:
        self.loop.stop()

    def wake(self) -> None:
        with self._lock:
            self._dirty = True
        self.loop.wake()

    # -- loading (GUI threads) ---------------------------------------------------------

    def load_recording(self, task: str, rec_id: str, keep_time: bool = False) -> Playback:
        """Load a recording onto the timeline (a replay with its source); pauses live."""
        primary = Track.open(self.services.store.reader(task, rec_id), task, rec_id)
        playback = Playback(primary, self._companion(primary))
        with self._lock:
            if keep_time and self.playback is not None:
                playback.seek(self.playback.t)
            self.playback, self.mode, self._fresh = playback, "recording", True
        self._pause_live()
        self.annotate.show_track(primary)
        self.training.follow_task(task)  # the dataset is the loaded recording's task
        if task in self.live.task.options:
            self.live.task.value = task  # type: ignore[misc]
        self.recommend.show_task(task, str(primary.meta.extra.get("variant", "default")))
        self.recordings.refresh(select=(task, rec_id))
        self.loop.wake()
        log.info(
            "loaded %s%s",
            primary.name,
            f" with {playback.companion.id}" if playback.companion else "",
        )
        return playback

    def reload(self) -> None:
        track = self.primary_track()
        if track is not None:
            self.load_recording(track.task, track.id, keep_time=True)

    def _companion(self, primary: Track) -> Track | None:
        source = primary.meta.source_id
        if primary.stage == "kinesthetic" or not source:
            return None
        try:
            return Track.open(
                self.services.store.reader(primary.task, source), primary.task, source
            )
        except (NotFoundError, DexForceError) as exc:
            log.info("source %s of %s not loaded: %s", source, primary.name, exc)
            return None

    def _load_failed(self, message: str) -> None:
        self.notify("Cannot load the recording", message, error=True)

    def activate_live(self) -> None:
        with self._lock:
            self.mode, self._dirty = "live", True
        self.loop.wake()

    def _recorded(self, recording: LiveRecording) -> None:
        """Load a recording the live session just finished (a thread of its own)."""
        task, rec_id = recording.path.parent.name, recording.path.stem
        try:
            self.load_recording(task, rec_id)
        except DexForceError as exc:
            self.notify("Recorded, but cannot load it", f"{task}/{rec_id}: {exc}", error=True)
            return
        self.notify("Recorded", f"{task}/{rec_id}: {recording.label} ({recording.reason})")

    def _pause_live(self) -> None:
        try:
            if self.services.live.snapshot().playing:
                self.services.live.pause()
        except LiveUnavailableError:
            pass

    # -- controllers' API (GUI threads) ------------------------------------------------

    def request_seek(self, t: float) -> None:
        with self._lock:
            self._seek = t
        self.loop.wake()

    def toggle_play(self) -> None:
        with self._lock:
            pb = self.playback
            if pb is None or self.mode != "recording":
                return
            if not pb.playing and pb.t >= pb.t_end and not pb.loop:
                pb.seek(pb.t_start)  # play again from the start
            pb.playing = not pb.playing
            self._dirty = True
        self.loop.wake()

    def step_frames(self, n: int) -> None:
        with self._lock:
            if self.playback is None or self.mode != "recording":
                return
            self.playback.step(n)
            self._dirty = True
        self.loop.wake()

    def set_speed(self, speed: float) -> None:
        with self._lock:
            if self.playback is not None:
                self.playback.speed = speed
                self._dirty = True
        self.loop.wake()

    def set_loop(self, loop: bool) -> None:
        with self._lock:
            if self.playback is not None:
                self.playback.loop = loop

    def set_k_f(self, k_f: float) -> None:
        with self._lock:
            self.k_f, self._dirty = k_f, True
        self.loop.wake()

    def primary_track(self) -> Track | None:
        pb = self.playback
        return None if pb is None else pb.primary

    def stage1_track(self) -> Track | None:
        pb = self.playback
        return None if pb is None else pb.stage1

    def current_time(self) -> float | None:
        pb = self.playback
        return None if pb is None or self.mode != "recording" else pb.t

    def notify(self, title: str, body: str, error: bool = False) -> None:
        (log.warning if error else log.info)("%s: %s", title, body)
        for client in self.server.get_clients().values():
            client.add_notification(
                title,
                body,
                auto_close_seconds=None if error else 5.0,
                color="red" if error else None,
            )

    # -- the frame thread --------------------------------------------------------------

    def _tick(self, now: float) -> None:
        dt, self._last_tick = now - self._last_tick, now
        if self.mode == "live":
            self._tick_live(now)
        elif self.mode == "recording":
            self._tick_recording(now, dt)

    def _tick_recording(self, now: float, dt: float) -> None:
        with self._lock:
            pb = self.playback
            if pb is None:
                return
            moved = False
            if self._seek is not None:
                pb.seek(self._seek)
                self._seek, moved = None, True
            moved = pb.advance(dt) or moved
            fresh, dirty = self._fresh, self._dirty
            self._fresh = self._dirty = False
            t, k_f = pb.t, self.k_f
        # The chart and readout follow at chart_hz, and catch up with the last move (a
        # scrub that ends within 1/chart_hz of the previous chart would leave them behind).
        late = t != self._chart_t and now - self._last_chart >= 1.0 / self.cfg.chart_hz
        chart_due = fresh or dirty or late
        if not (moved or chart_due):
            return
        if fresh or self.chart is None:
            self.chart = ForceChart(pb)
        chart = self.chart
        view = pb.view_at(t, k_f)
        with self.server.atomic():
            self.scene.draw(view)
            if fresh:
                self.live.hide()
                self.timeline.show_playback(pb, chart, k_f)
            elif moved or dirty:
                self.timeline.show_time(pb)
            if chart_due:
                self.timeline.show_chart(chart, t, k_f)
                self.timeline.show_readout(pb)
                self._last_chart, self._chart_t = now, t
            self.wrist.show(pb.primary, t)
        self.server.flush()
        self.frames_drawn += 1

    def _tick_live(self, now: float) -> None:
        self.live.flush_goals()
        snap = self.services.live.snapshot()
        with self._lock:
            dirty, self._dirty = self._dirty, False
            k_f = self.k_f
        if (snap.version == self._live_version and not dirty) or snap.frame is None:
            return
        if snap.qpos is None:
            return
        self._live_version = snap.version
        if snap.last_recording is not None and snap.last_recording is not self._seen_recording:
            self._seen_recording = snap.last_recording  # a new demo: load it (off this thread)
            threading.Thread(
                target=self._recorded, args=(snap.last_recording,), daemon=True
            ).start()
        key = ("live",) if snap.meta is None else scene_key(snap.meta)
        if self._live_scene is None or self._live_scene.key != key:
            self._live_scene = None if snap.model is None else SceneModel(snap.model, key)
        frame = snap.frame
        view = SceneView(
            scene=self._live_scene,
            data=None if self._live_scene is None else self._live_scene.pose_qpos(snap.qpos),
            fingers=snap.fingers,
            tips=frame.x_o,
            forces=frame.f,
            force_at=frame.x_o,
            targets=force_informed_targets(frame.x_o, frame.f, k_f),
        )
        # A new state (paused, recorded...) is shown at once: the next snapshot may be a
        # long way off (a paused sim publishes none).
        state = (
            snap.playing,
            snap.script_running,
            snap.recording_id,
            snap.last_recording,
            snap.error,
        )
        changed, self._live_state = state != self._live_state, state
        chart_due = dirty or changed or now - self._last_chart >= 1.0 / self.cfg.chart_hz
        with self.server.atomic():
            self.scene.draw(view)
            self.live.show(snap)
            if chart_due:
                status = self.live.status_text(snap)
                self.live.status.content = status
                data, series, bands, scales = live_chart(
                    snap.fingers, *self.live.chart_arrays(), LIVE_WINDOW_S
                )
                self.timeline.show_live(data, series, bands, scales, snap.sim_time, status)
                self._last_chart = now
            self.wrist.show_live(self._live_scene, snap.sim_time, now)
        self.server.flush()
        self.frames_drawn += 1
