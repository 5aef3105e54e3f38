"""`import_bag`: a ROS 2 bag of a real Allegro hand -> a studio recording.

The bag is streamed: every topic keeps only the samples around the next 30 Hz frame
(`ros2_streams`), so memory does not grow with its length. Per frame time T (t0 + k/30
s on the bag's header-stamp clock; t0 is when every required topic has begun):

- q: the mapped joints, linear between the JointState messages around T; qd from their
  velocity, else the slope between those messages; tau from effort, else 0;
- x_o: forward kinematics of the studio's Allegro model at q (`HandFK`): the `{f}_tip`
  sites, world;
- f, moment: each sensor's wrench, linear at T, minus its tare, turned into the world by
  the sensor frame R_distal(q) R_mount and signed by the map's convention, so f is the
  force the tip exerts on the environment (as `Hand.wrench` gives it in simulation);
- the wrist image whose stamp is nearest T within half a frame, if any;
- Stage-2 bags: the commanded targets (palm frame) turned into the world.

When /tf holds the fingertip frames, their positions in the palm frame are compared
with forward kinematics twice a second (`tf_check` in the result and the metadata, mm):
millimetres are the two models' difference, centimetres a wrong finger mapping. A
topic silent for longer than the map's `max_gap_s` ends the recording there, and a
damaged MCAP is read up to the damage; both are said in the result (`ended`).

Nothing is written until the map has been checked against the bag and its first
seconds have been read; the recording is written to a `.partial` name and renamed when
finished, and any error deletes it.
"""

from __future__ import annotations

import contextlib
import logging
import shutil
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from dexforce_core.constants import FRAME_HZ
from dexforce_core.errors import RecordingError
from dexforce_core.hand import JOINT_NAMES, in_contact
from dexforce_core.interop.hand_fk import HandFK
from dexforce_core.interop.ros2_bag import Bag, open_bag, sha256_of, stamp_ns
from dexforce_core.interop.ros2_map import load_map
from dexforce_core.interop.ros2_messages import (
    Readers,
    image_rgb,
)
from dexforce_core.interop.ros2_plan import Plan, Start, add_tf, is_static, make_plan, prime
from dexforce_core.interop.ros2_scene import Scene
from dexforce_core.interop.ros2_streams import ImageQueue, Stream
from dexforce_core.interop.ros2_tfcheck import CHECK_EVERY, TfCheck
from dexforce_core.kinds import IMPORT_STAGES, ImportStage
from dexforce_core.recording import Frame, RecordingWriter
from dexforce_core.recording.paths import new_recording_file, recording_id_from_path
from dexforce_core.validate import choice

log = logging.getLogger(__name__)

LAG_NS = 500_000_000
"""How far one topic may run ahead of another (transport delays) before a silent topic
counts as stopped, and how long a frame waits for its image."""
PROGRESS_EVERY = 90
STALL_CHECK_EVERY = 64
"""Messages without a new frame between checks for a topic that stopped."""
CROSSED, IMAGE = 1, 2  # what a message may make ready (`ImportRun._push`)

Progress = Callable[[float, str], None]


def _noop(fraction: float, message: str) -> None:
    pass


def import_bag(
    source: Path | str,
    out_dir: Path | str,
    *,
    map: dict | Path | None = None,  # noqa: A002 - the CLI's and REST's word
    preset: str | None = None,
    task: str | None = None,
    stage: ImportStage = "kinesthetic",
    variant: str = "default",
    source_id: str | None = None,
    source_name: str | None = None,
    delete_source: bool = False,
    progress: Progress | None = None,
) -> dict:
    """Import a ROS 2 MCAP file or rosbag2 folder as a recording under `out_dir`.

    Args:
        source: the bag. `delete_source` removes it afterwards, however the import ends
            (the server's uploads).
        map / preset: a map (dict or JSON file) and/or a preset name (`ros2_map`).
        task: the sim task the demo shows (its scene, fingers and initial configuration,
            so it can be replayed in simulation); None: a hand-only scene in `<out_dir>/ros2/`.
        stage: "kinesthetic" (Stage 1) or "replay" (a real Stage-2 bag, with targets).
        source_id: for a replay, the id of the demo whose targets the robot replayed.
        source_name: the file name the metadata records (default: the source's).

    Returns:
        JSON-able summary: recording path, id, frames, duration, fingers, images,
        tf_check (mm per finger), warnings, ended (why it stopped early, or None).

    Raises:
        ConfigError: a bad map (naming the field) or one the bag does not match.
        RecordingError: the file is not a bag, has no usable data, or is inconsistent
            (stamps going backwards, ...). Nothing is written then.
    """
    progress = progress or _noop
    try:
        choice("stage", stage, IMPORT_STAGES)
        rmap = load_map(map, preset)
        scene = Scene.build(task, variant)
        progress(0.0, "reading the start of the bag")
        with open_bag(source) as bag:
            plan = make_plan(bag, rmap, scene.fingers, stage)
            start = prime(bag, plan, scene.object_frame(rmap))
            fk = HandFK(scene.model, plan.names)
            init = scene.init(rmap, start, fk)
            progress(0.02, "hashing the bag")
            file = {"file": source_name or Path(source).name, "sha256": sha256_of(source)}
            meta = scene.meta(plan, init, source_id, file)
            run = ImportRun(bag, plan, start, fk, scene.image_size(rmap))
            path = run.write(out_dir, scene, meta, progress)
        result = run.summary(path, file)
        progress(1.0, f"imported {result['frames']} frames ({result['duration_s']:.1f} s)")
        return result
    finally:
        if delete_source:
            _remove(Path(source))


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


class ImportRun:
    """The streaming pass over a bag: topics -> frames (see the module docstring)."""

    def __init__(self, bag: Bag, plan: Plan, start: Start, fk: HandFK, image_size: int | None):
        self.bag, self.plan, self.fk, self.image_size = bag, plan, fk, image_size
        self.t0, self.bias = start.t0_ns, start.bias
        self.tf = start.tf.static_copy()  # timed edges are read again, near each check
        self.read = read = Readers(bag.decode, plan.rmap.joint_states, plan.joint_names)
        self.joint = Stream(plan.rmap.joint_states, read.joint, stamp_ns)
        self.wrench = [Stream(f.wrench, read.wrench(f.wrench), stamp_ns) for f in plan.fingers]
        palm = plan.rmap.palm_frame
        self.target = [
            Stream(f.target, read.point(f.target, palm), stamp_ns)
            for f in plan.fingers
            if f.target is not None
        ]
        self.state = [self.joint, *self.wrench, *self.target]
        self.by_topic = {s.topic: s for s in self.state}
        half = round(0.5e9 / FRAME_HZ)
        self.image = ImageQueue(plan.image_topic, stamp_ns, half) if plan.image_topic else None
        self.R_mount = np.stack([f.R_mount for f in plan.fingers])
        self.sign = np.array([f.sign for f in plan.fingers])
        self.R_palm, self.p_palm = fk.palm()
        self.checks = TfCheck(plan, self.tf, self.R_palm, self.p_palm)
        self.k = 0
        self.clock = 0
        self.pending: deque[tuple[int, Frame]] = deque()  # waiting for their image
        self.ended: str | None = None
        self.writer: RecordingWriter  # made by `write`
        self.n_images = 0

    @property
    def frame_ns(self) -> int:
        """The bag time of frame k."""
        return self.t0 + round(self.k * 1e9 / FRAME_HZ)

    # -- the pass ----------------------------------------------------------------------

    def write(self, out_dir: Path | str, scene: Scene, meta: Any, progress: Progress) -> Path:
        """Stream the bag into a new recording; returns its path (nothing left on error)."""
        path = new_recording_file(out_dir, scene.task, meta.stage, meta.seed)
        try:
            self.writer = RecordingWriter(
                path,
                meta,
                joint_names=JOINT_NAMES,
                scene_xml=scene.scene_xml,
                scene_assets=scene.scene_assets,
            )
        except BaseException:
            _rmdir_if_empty(path.parent)
            raise
        try:
            self._pass(progress)
            if self.writer.n_frames == 0:
                raise RecordingError(self._nothing_usable())
            return self.writer.finish(extra={"ros2": {**meta.extra["ros2"], **self.report()}})
        except BaseException:
            self.writer.abort()
            _rmdir_if_empty(path.parent)
            raise

    def _pass(self, progress: Progress) -> None:
        last_report, waited = 0, 0
        for topic, log_ns, raw in self.bag.messages(self.plan.topics):
            self.clock = max(self.clock, log_ns)
            step = self._push(topic, log_ns, raw)
            made = step == CROSSED and self._emit()
            if step == IMAGE:
                self._flush(final=False)
            waited = 0 if made else waited + 1
            if waited >= STALL_CHECK_EVERY:  # also decides frames still waiting for images
                waited = 0
                self._stalled()
                self._flush(final=False)
            if self.ended:
                break
            if self.k - last_report >= PROGRESS_EVERY:
                last_report = self.k
                t = self.k / FRAME_HZ
                progress(0.03 + 0.96 * self.bag.fraction_read(), f"{self.k} frames ({t:.0f} s)")
        if self.image is not None:
            self.image.ended = True
        if self.bag.damage and not self.ended:
            self.ended = f"the bag is damaged ({self.bag.damage}); imported what came before"
        self._flush(final=True)

    def _push(self, topic: str, log_ns: int, raw: bytes) -> int:
        """Take one message: CROSSED when a state topic reached the next frame's time,
        IMAGE for an image, else 0."""
        stream = self.by_topic.get(topic)
        if stream is not None:
            stream.push(log_ns, raw)
            return CROSSED if (stream.newest_ns or 0) >= self.frame_ns else 0
        if self.image is not None and topic == self.image.topic:
            self.image.push(log_ns, raw)
            return IMAGE
        if is_static(topic) or self.checks.wants(raw, self.t0):
            add_tf(self.tf, topic, self.bag.decode(topic, raw))
            self.checks.saw(raw)
        return 0

    def _emit(self) -> bool:
        """Make the frames every state topic has reached; whether any was made."""
        k0 = self.k
        while self.ended is None and all(
            s.newest_ns is not None and s.newest_ns >= self.frame_ns for s in self.state
        ):
            T = self.frame_ns
            gap, ns = max(((s, s.gap_at(T)) for s in self.state), key=lambda x: x[1])
            if ns > self.plan.rmap.max_gap_s * 1e9:
                self.ended = (
                    f"{gap.topic} has no message for {ns / 1e9:.3f} s around "
                    f"t={(T - self.t0) / 1e9:.2f} s (the map's max_gap_s is "
                    f"{self.plan.rmap.max_gap_s:g}); the recording ends there"
                )
                break
            self.pending.append((T, self._frame(T)))
            self.k += 1
            for s in self.state:
                s.trim(self.frame_ns)
        self._flush(final=False)
        return self.k > k0

    def _stalled(self) -> None:
        ahead = max((s.newest_ns or 0) for s in self.state)
        T = self.frame_ns
        for s in self.state:
            if self.ended is None and (s.newest_ns or 0) < T and ahead - T > self._slack():
                self.ended = (
                    f"{s.topic} stopped at t={((s.newest_ns or self.t0) - self.t0) / 1e9:.2f} s "
                    f"while other topics went on; the recording ends there"
                )

    def _slack(self) -> float:
        return self.plan.rmap.max_gap_s * 1e9 + LAG_NS

    def _flush(self, final: bool) -> None:
        """Write the frames whose image is decided (all of them at the end)."""
        image = self.image
        while self.pending:
            T, frame = self.pending[0]
            if image is not None and not final and not image.ready(T, self.clock, LAG_NS):
                break
            self.pending.popleft()
            raw = None if image is None else image.pick(T)
            if image is not None and raw is not None:
                frame.image = image_rgb(self.read.image(image.topic, raw), self.image_size)
                self.n_images += 1
            self.writer.write(frame)
        self.checks.evaluate(self.clock, final)

    # -- one frame ---------------------------------------------------------------------

    def _frame(self, T: int) -> Frame:
        jv = self.joint.at(T)
        q = jv[:16]
        qd = jv[16:32] if np.isfinite(jv[16:32]).all() else self.joint.slope(T)[:16]
        tau = jv[32:] if np.isfinite(jv[32:]).all() else np.zeros(16)
        self.fk.pose(q)
        R_d, p_d = self.fk.distal()
        w = np.stack([s.at(T) for s in self.wrench]) - self.bias  # (n, 6), sensor frames
        R_s = R_d @ self.R_mount
        f = self.sign[:, None] * np.einsum("nij,nj->ni", R_s, w[:, :3])
        moment = self.sign[:, None] * np.einsum("nij,nj->ni", R_s, w[:, 3:])
        targets = None
        if self.target:
            x_b = np.stack([s.at(T) for s in self.target])
            targets = self.p_palm + x_b @ self.R_palm.T
        if self.k % CHECK_EVERY == 0:
            self.checks.queue(T, R_d, p_d)
        return Frame(
            t=(T - self.t0) / 1e9,
            x_o=self.fk.tips(),
            f=f,
            moment=moment,
            contact=in_contact(f),
            q=q,
            qd=qd,
            tau=tau,
            targets=targets,
            links=self.fk.links(),
        )

    # -- reporting ---------------------------------------------------------------------

    def _nothing_usable(self) -> str:
        why = self.ended or "the bag ends before the first frame"
        return f"{self.bag.path.name}: no frame could be made ({why})"

    def report(self) -> dict[str, Any]:
        """What the metadata keeps about the pass (`extra["ros2"]`, with the map)."""
        streams = {
            s.topic: {
                "messages": s.count,
                "max_gap_ms": round(s.max_gap_ns / 1e6, 3),
                "zero_stamps": s.zero_stamps,
                "repeated_stamps": s.repeats,
            }
            for s in self.state
        }
        if self.image is not None:
            streams[self.image.topic] = {
                "messages": self.image.count,
                "zero_stamps": self.image.zero_stamps,
                "frames_with_image": self.n_images,
            }
        return {
            "start_ns": self.t0,
            "tare": dict(zip(self.plan.names, self.bias.round(9).tolist(), strict=True)),
            "topics": streams,
            "tf_check": self.checks.summary(),
            "ended": self.ended,
            "skipped_fingers": list(self.plan.skipped),
        }

    def summary(self, path: Path, file: dict[str, Any]) -> dict[str, Any]:
        """The import's result (see `import_bag`)."""
        n = self.writer.n_frames
        report = self.report()
        return {
            "recording": str(path),
            "task": path.parent.name,
            "id": recording_id_from_path(path),
            "stage": self.plan.stage,
            "frames": n,
            "duration_s": (n - 1) / FRAME_HZ,
            "fingers": list(self.plan.names),
            "images": self.n_images,
            "tf_check": report["tf_check"],
            "warnings": self.checks.warnings() + _skip_warning(self.plan.skipped),
            "ended": self.ended,
            "source": file,
        }


def _skip_warning(skipped: tuple[str, ...]) -> list[str]:
    if not skipped:
        return []
    return [f"the bag has no wrench topic for {', '.join(skipped)} (preset fingers skipped)"]


def _rmdir_if_empty(folder: Path) -> None:
    with contextlib.suppress(OSError):  # not empty, or already gone
        folder.rmdir()
