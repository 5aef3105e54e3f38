"""What an import reads and how, checked against the bag before anything is written.

`make_plan` resolves a map against a bag's topics (every named topic must exist with
the right message type; a preset's optional fingers without a topic are skipped);
`prime` reads the bag's first seconds: the start time t0 (when every required topic
has begun), each sensor's tare (mean reading over the map's window, sensor frame), the
first JointState's names and, when the object's pose comes from /tf, that pose.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from dexforce_core.errors import ConfigError, RecordingError
from dexforce_core.interop.ros2_bag import Bag, check_topic, stamp_ns
from dexforce_core.interop.ros2_map import STUDIO_JOINTS, FingerMap, Ros2Map
from dexforce_core.interop.ros2_messages import (
    IMAGE,
    JOINT_STATE,
    POINT,
    TF_MESSAGE,
    WRENCH,
    Readers,
    message_types,
    tf_edges,
)
from dexforce_core.interop.ros2_streams import Stream
from dexforce_core.interop.tf_tree import TfTree
from dexforce_core.kinds import FINGERS, Stage
from dexforce_core.transforms import mat_from_quat

log = logging.getLogger(__name__)

OBJECT_WINDOW_NS = 1_000_000_000
"""How long after t0 the object's frame may first appear in /tf."""


@dataclass(frozen=True)
class FingerPlan:
    """One imported finger: its wrench topic, sensor rotation and sign, /tf frame, target.

    `R_mount` (3, 3) turns sensor-frame vectors into the distal link's frame; `sign` is
    +1 when the sensor reads the force the tip exerts on the environment, else -1."""

    name: str
    wrench: str
    R_mount: np.ndarray
    sign: float
    tf_frame: str | None
    tf_point: np.ndarray
    target: str | None


@dataclass(frozen=True)
class Plan:
    """Everything the import reads: topics, fingers (recording order), image, /tf."""

    rmap: Ros2Map
    stage: Stage
    fingers: tuple[FingerPlan, ...]
    joint_names: tuple[str, ...]
    """The bag's joint names in studio order (`STUDIO_JOINTS`)."""
    image_topic: str | None
    tf_topics: tuple[str, ...]
    skipped: tuple[str, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fingers)

    @property
    def state_topics(self) -> tuple[str, ...]:
        """Topics every frame interpolates: joints, wrenches, targets."""
        out = [self.rmap.joint_states, *(f.wrench for f in self.fingers)]
        return tuple(out + [f.target for f in self.fingers if f.target is not None])

    @property
    def topics(self) -> tuple[str, ...]:
        image = (self.image_topic,) if self.image_topic else ()
        return self.state_topics + image + self.tf_topics


def make_plan(bag: Bag, rmap: Ros2Map, fingers: tuple[str, ...] | None, stage: Stage) -> Plan:
    """Check `rmap` against `bag`; `fingers` are the task's (all required) or None (the
    map's; optional ones without a topic are skipped). ConfigError/RecordingError say
    what is wrong."""
    types = message_types(bag.topics)
    if WRENCH not in types:
        listed = ", ".join(f"{t} ({i.msgtype})" for t, i in sorted(bag.topics.items()))
        raise RecordingError(
            f"{bag.path.name} has no {WRENCH} topic: an imported demo needs the fingertip "
            f"forces; its topics: {listed or 'none'}"
        )
    check_topic(bag, rmap.joint_states, JOINT_STATE, "joint_states")
    chosen, skipped = _fingers(bag, rmap, fingers)
    mapped = rmap.finger_maps()
    plans = tuple(_finger_plan(bag, f, mapped[f], stage) for f in chosen)
    image = None
    if rmap.image is not None:
        check_topic(bag, rmap.image.topic, IMAGE, "image")
        image = rmap.image.topic
    tf = tuple(t for t in rmap.tf_topics if t in bag.topics)
    for t in tf:
        check_topic(bag, t, TF_MESSAGE, "tf")
    names = rmap.joint_of()
    return Plan(rmap, stage, plans, tuple(names[j] for j in STUDIO_JOINTS), image, tf, skipped)


def _fingers(
    bag: Bag, rmap: Ros2Map, fingers: tuple[str, ...] | None
) -> tuple[list[str], tuple[str, ...]]:
    mapped = rmap.finger_maps()
    if fingers is not None:
        missing = [f for f in fingers if f not in mapped]
        if missing:
            raise ConfigError(
                f"the task uses fingers {', '.join(fingers)}; the map has no sensor for "
                f"{', '.join(missing)} (it maps {', '.join(mapped)})"
            )
        return list(fingers), ()
    chosen: list[str] = [
        f
        for f in FINGERS
        if f in mapped and not (mapped[f].optional and mapped[f].wrench not in bag.topics)
    ]
    skipped = tuple(f for f in mapped if f not in chosen)
    if not chosen:
        wanted = ", ".join(m.wrench for m in mapped.values())
        have = ", ".join(message_types(bag.topics).get(WRENCH, []))
        raise ConfigError(
            f"none of the map's wrench topics ({wanted}) is in {bag.path.name}; "
            f"its {WRENCH} topics: {have}. Name them in a map's fingers"
        )
    return chosen, skipped


def _finger_plan(bag: Bag, name: str, fmap: FingerMap, stage: Stage) -> FingerPlan:
    check_topic(bag, fmap.wrench, WRENCH, f"{name} wrench")
    target = None
    if stage == "replay":
        if fmap.target is None:
            raise ConfigError(
                f"a Stage-2 (replay) import needs the commanded targets: give fingers.{name}"
                f".target, the {POINT} topic the robot tracked (`dexforce targets` writes "
                "/dexforce/targets/<finger>)"
            )
        check_topic(bag, fmap.target, POINT, f"{name} target")
        target = fmap.target
    quat = (1.0, 0.0, 0.0, 0.0) if fmap.mount is None else fmap.mount.quat_wxyz
    return FingerPlan(
        name=name,
        wrench=fmap.wrench,
        R_mount=mat_from_quat(np.array(quat)),
        sign=1.0 if fmap.convention == "tip_on_environment" else -1.0,
        tf_frame=fmap.tf_frame,
        tf_point=np.array(fmap.tf_point, dtype=np.float64),
        target=target,
    )


@dataclass(frozen=True)
class Start:
    """What the bag's first seconds say: t0 (ns), tares (n, 6) and the early /tf."""

    t0_ns: int
    bias: np.ndarray
    tf: TfTree


def is_static(tf_topic: str) -> bool:
    """Whether a TFMessage topic holds static transforms (`/tf_static` and the like)."""
    return tf_topic.endswith("tf_static")


def add_tf(tree: TfTree, topic: str, msg: object) -> None:
    """Add a decoded TFMessage of `topic` to `tree` (static when the topic is)."""
    static = is_static(topic)
    for parent, child, t_ns, pos, quat in tf_edges(msg):
        tree.add(parent, child, pos, quat, None if static else t_ns)


def prime(bag: Bag, plan: Plan, object_frame: str | None) -> Start:
    """Read the start of the bag (see the module docstring); errors say what is missing."""
    rmap = plan.rmap
    read = Readers(bag.decode, rmap.joint_states, plan.joint_names)
    streams = {f.wrench: Stream(f.wrench, read.wrench(f.wrench), stamp_ns) for f in plan.fingers}
    first_joint: int | None = None
    tf = TfTree()
    t0: int | None = None
    tare0, tare1 = (round(s * 1e9) for s in rmap.tare_s)
    for topic, log_ns, raw in bag.messages([rmap.joint_states, *streams, *plan.tf_topics]):
        if topic == rmap.joint_states:
            if first_joint is None:
                read.joint(raw)  # every mapped joint is there
                first_joint = stamp_ns(raw) or log_ns
        elif topic in streams:
            streams[topic].push(log_ns, raw)
        elif is_static(topic) or (object_frame and (t0 is None or log_ns < t0 + OBJECT_WINDOW_NS)):
            add_tf(tf, topic, bag.decode(topic, raw))
        starts = [first_joint, *(s.first_ns for s in streams.values())]
        if t0 is None and None not in starts:
            t0 = max(s for s in starts if s is not None)
        if t0 is not None and _primed(streams, t0 + tare1, log_ns, t0, object_frame):
            break
    if t0 is None:
        silent = [t for t, s in streams.items() if s.first_ns is None]
        silent += [rmap.joint_states] if first_joint is None else []
        raise RecordingError(f"{bag.path.name}: no messages on {', '.join(silent)}")
    return Start(t0, _tares(bag, streams, t0 + tare0, t0 + tare1, rmap.tare_s), tf)


def _primed(
    streams: dict[str, Stream], tare_end: int, log_ns: int, t0: int, object_frame: str | None
) -> bool:
    done = all(s.newest_ns is not None and s.newest_ns > tare_end for s in streams.values())
    return done and (object_frame is None or log_ns >= t0 + OBJECT_WINDOW_NS)


def _tares(
    bag: Bag, streams: dict[str, Stream], a_ns: int, b_ns: int, window: tuple[float, float]
) -> np.ndarray:
    out = []
    for topic, stream in streams.items():
        if stream.newest_ns is None or stream.newest_ns < b_ns:
            raise RecordingError(
                f"{bag.path.name}: {topic} ends before the end of the tare window "
                f"{list(window)} s; shorten the map's tare_s"
            )
        mean = stream.mean(a_ns, b_ns)
        if mean is None:
            raise RecordingError(f"{topic} has no sample in the tare window {list(window)} s")
        out.append(mean)
    return np.array(out)
