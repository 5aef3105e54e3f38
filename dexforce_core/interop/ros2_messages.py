"""Decoded ROS 2 messages -> the numbers the import uses.

Both readers (mcap-ros2-support, rosbags) give objects with the ROS field names as
attributes and sequences as lists or numpy arrays, so one function per message type
serves both. Quaternions come in as x y z w and leave as w x y z.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from PIL import Image

from dexforce_core.errors import ConfigError, RecordingError
from dexforce_core.interop.ros2_cdr import FastDecoder, JointNumbers

JOINT_STATE = "sensor_msgs/msg/JointState"
WRENCH = "geometry_msgs/msg/WrenchStamped"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
IMAGE = "sensor_msgs/msg/CompressedImage"
POINT = "geometry_msgs/msg/PointStamped"
MAX_IMAGE_PIXELS = 4096 * 4096


def stamp_of(header: Any) -> int:
    """A std_msgs/Header's stamp, ns."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


class JointIndex:
    """Picks the studio's 16 joints out of JointState messages, by name.

    `bag_names[k]` is the bag's name of studio joint k. Extra joints are ignored; a
    missing one is a ConfigError naming it and the joints the bag has.
    """

    def __init__(self, topic: str, bag_names: Sequence[str]) -> None:
        self.topic = topic
        self.bag_names = tuple(bag_names)
        self._cache: dict[tuple[str, ...], np.ndarray] = {}

    def index(self, names: Sequence[str]) -> np.ndarray:
        key = tuple(names)
        idx = self._cache.get(key)
        if idx is None:
            where = {n: i for i, n in enumerate(key)}
            missing = [n for n in self.bag_names if n not in where]
            if missing:
                raise ConfigError(
                    f"{self.topic} has no joint {', '.join(missing)} that the map names; "
                    f"its joints: {', '.join(key) or 'none'}"
                )
            idx = self._cache[key] = np.array([where[n] for n in self.bag_names])
        return idx

    def values(self, numbers: JointNumbers) -> np.ndarray:
        """(48,): q (16) rad, qd (16) rad/s, tau (16) N m in studio order; qd and tau
        are NaN when the message leaves velocity or effort empty."""
        names, q, velocity, effort = numbers
        idx = self.index(names)
        n = len(names)
        if len(q) != n:
            raise RecordingError(
                f"{self.topic}: {len(q)} positions for {n} joint names; they must match"
            )
        out = np.full(48, np.nan)
        out[:16] = q[idx]
        for k, values in ((1, velocity), (2, effort)):
            if len(values) == n:
                out[16 * k : 16 * (k + 1)] = values[idx]
        if not np.isfinite(out[:16]).all():
            raise RecordingError(f"{self.topic}: a joint position is NaN or infinite")
        return out


class Readers:
    """Raw messages -> the numbers the streams interpolate (`ros2_cdr`'s checked fast
    path for wrenches and joints).

    Args:
        decode: the bag's decoder, (topic, raw) -> message object.
        joint_topic / bag_joint_names: the JointState topic, the bag's names of the
            studio's 16 joints in studio order.
    """

    def __init__(
        self, decode: Callable[[str, bytes], Any], joint_topic: str, bag_joint_names: Sequence[str]
    ) -> None:
        self.decode = decode
        self.fast = FastDecoder(decode)
        self.joint_topic = joint_topic
        self.joints = JointIndex(joint_topic, bag_joint_names)

    def joint(self, raw: bytes) -> np.ndarray:
        """(48,) of `JointIndex.values`."""
        return self.joints.values(self.fast.read("joint_state", self.joint_topic, raw))

    def wrench(self, topic: str) -> Callable[[bytes], np.ndarray]:
        """raw -> (6,): force (N) and torque (N m) in the sensor frame."""

        def read(raw: bytes) -> np.ndarray:
            out = self.fast.read("wrench", topic, raw)
            if not np.isfinite(out).all():
                raise RecordingError(f"{topic}: a wrench is NaN or infinite")
            return out

        return read

    def image(self, topic: str, raw: bytes) -> bytes:
        """The compressed bytes of a CompressedImage."""
        return self.fast.read("image", topic, raw)

    def point(self, topic: str, frame: str) -> Callable[[bytes], np.ndarray]:
        """raw -> (3,) m of a PointStamped in `frame`."""
        return lambda raw: point_values(self.decode(topic, raw), frame)


def point_values(msg: Any, frame: str) -> np.ndarray:
    """(3,) m: a PointStamped in `frame` (an empty frame_id is taken to be it)."""
    got = str(msg.header.frame_id).lstrip("/")
    if got and got != frame.lstrip("/"):
        raise ConfigError(f"a target point is in frame {got!r}; the map's palm frame is {frame!r}")
    p = msg.point
    return np.array([p.x, p.y, p.z], dtype=np.float64)


def tf_edges(msg: Any) -> list[tuple[str, str, int, np.ndarray, np.ndarray]]:
    """(parent, child, stamp ns, position (3,) m, quaternion wxyz (4,)) per transform."""
    out = []
    for tr in msg.transforms:
        p, r = tr.transform.translation, tr.transform.rotation
        out.append(
            (
                str(tr.header.frame_id),
                str(tr.child_frame_id),
                stamp_of(tr.header),
                np.array([p.x, p.y, p.z], dtype=np.float64),
                np.array([r.w, r.x, r.y, r.z], dtype=np.float64),
            )
        )
    return out


def image_rgb(raw: bytes, size: int | None) -> np.ndarray:
    """A compressed image's bytes (JPEG or PNG) as (H, W, 3) uint8; with `size`,
    centre-cropped to a square and scaled to size x size pixels (JPEGs are decoded at
    reduced scale)."""
    try:
        with Image.open(io.BytesIO(raw)) as img:
            if img.format not in ("JPEG", "PNG"):
                raise RecordingError(f"wrist image format {img.format}; allowed: JPEG, PNG")
            if img.width * img.height > MAX_IMAGE_PIXELS:
                raise RecordingError(f"a wrist image of {img.width}x{img.height} px is too big")
            if size is not None and img.format == "JPEG":
                img.draft("RGB", (size, size))
            rgb = img.convert("RGB")
    except RecordingError:
        raise
    except Exception as exc:  # PIL raises several types for corrupt data
        raise RecordingError(f"cannot decode a wrist image: {type(exc).__name__}: {exc}") from None
    if size is not None:
        side = min(rgb.width, rgb.height)
        left, top = (rgb.width - side) // 2, (rgb.height - side) // 2
        rgb = rgb.crop((left, top, left + side, top + side)).resize(
            (size, size), Image.Resampling.BILINEAR
        )
    return np.asarray(rgb)


def message_types(topics: Mapping[str, Any]) -> dict[str, list[str]]:
    """Message type -> its topics, sorted (for error messages)."""
    out: dict[str, list[str]] = {}
    for topic, info in sorted(topics.items()):
        out.setdefault(info.msgtype, []).append(topic)
    return out
