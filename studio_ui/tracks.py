"""What the timeline plays: `Track` (one loaded recording), `Playback` and `SceneView`.

A `Playback` holds a primary track and optionally a companion -- a Stage-2 replay and
the Stage-1 demo it came from, in either role -- on one sim-time axis (both start at
t = 0). `view_at(t, k_f)` composes what the 3D view draws at time t:

- the hand and objects posed from the primary track;
- Stage-1 fingertips x_o (blue) and, with a companion, Stage-2 fingertips (green);
- forces f measured by the primary track, drawn at its fingertips;
- force-informed targets x_f = x_o + k_f f from the Stage-1 data when there is any
  (so they follow the k_f slider), else the targets the primary track recorded.

Between two recorded frames the view is interpolated (linear; quaternions normalised
lerp), so playback is drawn at the page's rate rather than in 30 Hz steps; at a
frame's own time it is that frame exactly.

Everything here is plain data and numpy; no viser.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from dexforce_core.control import force_informed_targets
from dexforce_core.errors import NotFoundError
from dexforce_core.fidelity import Forces, replay_fidelity
from dexforce_core.recording import Annotation, RecordingMeta, RecordingReader
from studio_ui.scene_model import SceneModel, for_recording

SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0)


@dataclass
class Track:
    """One loaded recording: metadata, its per-frame arrays and the model that poses it."""

    task: str
    id: str
    meta: RecordingMeta
    reader: RecordingReader
    arrays: dict[str, np.ndarray]
    events: list[Annotation]
    scene: SceneModel | None
    objects: tuple[str, ...] = field(default=())

    @classmethod
    def open(cls, reader: RecordingReader, task: str, rec_id: str) -> Track:
        """Load a recording's arrays, events and scene model (RecordingError if unreadable)."""
        arrays = reader.arrays()
        objects = tuple(
            k[len("objects/") : -len("/pos")]
            for k in arrays
            if k.startswith("objects/") and k.endswith("/pos")
        )
        scene = for_recording(reader.meta, reader.scene_xml, reader.scene_assets())
        if scene is not None:
            scene.bind(reader.joint_names, objects)
        return cls(task, rec_id, reader.meta, reader, arrays, reader.events(), scene, objects)

    @property
    def name(self) -> str:
        return f"{self.task}/{self.id}"

    @property
    def t(self) -> np.ndarray:
        return self.arrays["t"]

    @property
    def stage(self) -> str:
        return self.meta.stage

    @property
    def fingers(self) -> tuple[str, ...]:
        return self.meta.fingers

    @property
    def has_images(self) -> bool:
        return "image_t" in self.arrays and len(self.arrays["image_t"]) > 0

    def index(self, t: float) -> int:
        """The frame at or before `t` s (the first frame when earlier)."""
        i = int(np.searchsorted(self.t, t, side="right")) - 1
        return min(max(i, 0), len(self.t) - 1)

    def blend(self, t: float) -> tuple[int, float]:
        """(i, w): `t` lies a fraction w in [0, 1] of the way from frame i to frame i + 1."""
        i = self.index(t)
        if i + 1 >= len(self.t):
            return i, 0.0
        w = (t - self.t[i]) / (self.t[i + 1] - self.t[i])
        return i, float(min(max(w, 0.0), 1.0))

    def sample(self, key: str, t: float) -> np.ndarray:
        """Array `key` at time `t`, linearly interpolated between the frames around it
        (exactly frame i at its own time)."""
        i, w = self.blend(t)
        a = self.arrays[key]
        return a[i] if w == 0.0 else a[i] + w * (a[i + 1] - a[i])

    def pose(self, t: float) -> mujoco.MjData | None:
        """The model posed at time `t` (joints and object positions interpolated,
        orientations normalised-lerped), or None without a model."""
        if self.scene is None:
            return None
        objects = {
            n: (self.sample(f"objects/{n}/pos", t), _nlerp(self, f"objects/{n}/quat", t))
            for n in self.objects
        }
        return self.scene.pose(self.sample("q", t), objects)


@dataclass(frozen=True)
class SceneView:
    """What the 3D view shows in one frame; arrays are (n_fingers, 3), m or N, world."""

    scene: SceneModel | None
    data: mujoco.MjData | None
    fingers: tuple[str, ...]
    tips: np.ndarray
    forces: np.ndarray
    force_at: np.ndarray
    targets: np.ndarray | None = None
    stage2_tips: np.ndarray | None = None


class Playback:
    """A primary track (and companion) on one time axis, with play state.

    Not thread-safe: the studio changes it under its own lock.
    """

    def __init__(self, primary: Track, companion: Track | None = None) -> None:
        self.primary = primary
        self.companion = companion
        ends = [primary.t[-1]] + ([companion.t[-1]] if companion is not None else [])
        self.t_start = float(primary.t[0])
        self.t_end = float(max(ends))
        self.t = self.t_start
        self.playing = False
        self.speed = 1.0
        self.loop = False

    @property
    def stage1(self) -> Track | None:
        """The kinesthetic (Stage-1) track of the pair, if any."""
        for track in (self.primary, self.companion):
            if track is not None and track.stage == "kinesthetic":
                return track
        return None

    def fidelity(self) -> dict | None:
        """The force fidelity of the pair's replay against its demo (`replay_fidelity`:
        stored, else measured on the two tracks); None without a replay."""
        replay = next(
            (t for t in (self.primary, self.companion) if t is not None and t.stage == "replay"),
            None,
        )
        if replay is None:
            return None
        demo = self.stage1

        def pair() -> tuple[Forces, Forces]:
            if demo is None or demo.id != replay.meta.source_id:
                raise NotFoundError(
                    "it is not loaded (missing from the data folder, or unreadable)"
                )
            return Forces.of(demo.arrays, demo.fingers), Forces.of(replay.arrays, replay.fingers)

        return replay_fidelity(replay.meta, pair)

    @property
    def frame_dt(self) -> float:
        return 1.0 / self.primary.meta.rate_hz

    def seek(self, t: float) -> float:
        self.t = float(min(max(t, self.t_start), self.t_end))
        return self.t

    def step(self, frames: int) -> float:
        """Move by whole frames of the primary track (clamped at both ends)."""
        i = self.primary.index(self.t + 1e-9) + frames
        i = min(max(i, 0), len(self.primary.t) - 1)
        self.playing = False
        return self.seek(float(self.primary.t[i]))

    def advance(self, wall_dt: float) -> bool:
        """Advance by `wall_dt * speed` while playing; wraps with `loop`, else stops at the
        end. Returns whether the time changed."""
        if not self.playing:
            return False
        t = self.t + wall_dt * self.speed
        if t > self.t_end:
            if self.loop:
                t = self.t_start + (t - self.t_end) % max(self.t_end - self.t_start, 1e-9)
            else:
                t, self.playing = self.t_end, False
        changed = t != self.t
        self.t = t
        return changed

    def view_at(self, t: float, k_f: float) -> SceneView:
        """The scene at time `t` with targets for `k_f` (see the module docstring).

        Between two frames everything is interpolated, so playback draws smoothly at
        the page's frame rate, faster than the recording's 30 Hz."""
        p = self.primary
        x_o = p.sample("x_o", t)
        tips, stage2 = x_o, None
        other = self.companion
        if other is not None and other.fingers == p.fingers:
            if p.stage == "kinesthetic":
                stage2 = other.sample("x_o", t)
            else:
                tips, stage2 = other.sample("x_o", t), x_o
        s1 = self.stage1
        targets: np.ndarray | None
        if s1 is not None:
            targets = force_informed_targets(s1.sample("x_o", t), s1.sample("f", t), k_f)
        else:
            targets = p.sample("targets", t) if "targets" in p.arrays else None
        return SceneView(
            scene=p.scene,
            data=p.pose(t),
            fingers=p.fingers,
            tips=tips,
            forces=p.sample("f", t),
            force_at=x_o,
            targets=targets,
            stage2_tips=stage2,
        )


def _nlerp(track: Track, key: str, t: float) -> np.ndarray:
    """Quaternion (wxyz) `key` at `t`: normalised lerp on the shorter arc."""
    i, w = track.blend(t)
    q = track.arrays[key]
    if w == 0.0:
        return q[i]
    b = q[i + 1] if np.dot(q[i], q[i + 1]) >= 0 else -q[i + 1]
    out = q[i] + w * (b - q[i])
    return out / np.linalg.norm(out)
