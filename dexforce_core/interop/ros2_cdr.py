"""The busiest message types' contents read straight from their CDR bytes.

A 10-minute, 4-finger bag holds 1.2 M WrenchStamped and 60 k JointState messages and
18 k images; the import interpolates between a fraction of them, but even those cost
hundreds of microseconds each through a generic decoder (an image's bytes, a loop
over them). Both layouts are fixed by their message
definitions, so their numbers sit at offsets that follow from the strings before them
(CDR: a 4-byte encapsulation header, then fields aligned to their size, measured from
the end of that header; XCDR2 aligns 8-byte numbers to 4).

`FastDecoder` checks the fast reading against the bag's own decoder (mcap-ros2-support
or rosbags) on the first message of every topic, and keeps using that decoder for a
topic where the two disagree, so the fast path can make an import faster, never wrong.
"""

from __future__ import annotations

import logging
import struct
from collections.abc import Callable
from typing import Any

import numpy as np

from dexforce_core.errors import RecordingError

log = logging.getLogger(__name__)

JointNumbers = tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]
"""(names, position, velocity, effort) of a JointState."""


class _Cursor:
    """Reads CDR fields in order from a message's bytes."""

    def __init__(self, raw: bytes) -> None:
        if len(raw) < 12 or raw[0] != 0 or raw[1] not in (0, 1, 6, 7):
            raise RecordingError(f"not a plain CDR message (header {raw[:4].hex()})")
        self.raw, self.at = raw, 4
        self.order = "<" if raw[1] & 1 else ">"
        self.wide = 8 if raw[1] in (0, 1) else 4  # alignment of 8-byte numbers

    def align(self, n: int) -> None:
        self.at += (-(self.at - 4)) % n

    def u32(self) -> int:
        self.align(4)
        (v,) = struct.unpack_from(self.order + "I", self.raw, self.at)
        self.at += 4
        return v

    def string(self) -> str:
        n = self.u32()
        text = self.raw[self.at : self.at + n - 1].decode("utf-8")
        self.at += n
        return text

    def doubles(self, n: int) -> np.ndarray:
        if n == 0:  # an empty sequence has no padding before its (absent) elements
            return np.zeros(0)
        self.align(self.wide)
        out = np.frombuffer(self.raw, dtype=self.order + "f8", count=n, offset=self.at)
        self.at += 8 * n
        return out.astype(np.float64)

    def header(self) -> None:
        self.at += 8  # stamp: int32 sec, uint32 nanosec
        self.string()  # frame_id


def wrench(raw: bytes) -> np.ndarray:
    """(6,) force and torque of a geometry_msgs/msg/WrenchStamped."""
    c = _Cursor(raw)
    c.header()
    return c.doubles(6)


def joint_state(raw: bytes) -> JointNumbers:
    """Names and numbers of a sensor_msgs/msg/JointState."""
    c = _Cursor(raw)
    c.header()
    names = tuple(c.string() for _ in range(c.u32()))
    position = c.doubles(c.u32())
    velocity = c.doubles(c.u32())
    effort = c.doubles(c.u32())
    return names, position, velocity, effort


def image_data(raw: bytes) -> bytes:
    """The `data` (JPEG or PNG bytes) of a sensor_msgs/msg/CompressedImage."""
    c = _Cursor(raw)
    c.header()
    c.string()  # format
    n = c.u32()
    if c.at + n > len(raw):
        raise RecordingError("a CompressedImage is shorter than its data says")
    return raw[c.at : c.at + n]


def _slow_image_data(msg: Any) -> bytes:
    data = msg.data
    return data.tobytes() if hasattr(data, "tobytes") else bytes(data)


def _slow_wrench(msg: Any) -> np.ndarray:
    f, t = msg.wrench.force, msg.wrench.torque
    return np.array([f.x, f.y, f.z, t.x, t.y, t.z], dtype=np.float64)


def _slow_joint_state(msg: Any) -> JointNumbers:
    return (
        tuple(str(n) for n in msg.name),
        *(np.asarray(v, dtype=np.float64) for v in (msg.position, msg.velocity, msg.effort)),
    )  # type: ignore[return-value]


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return a.shape == np.shape(b) and np.array_equal(a, b, equal_nan=True)
    return bool(a == b)


class FastDecoder:
    """Per-topic readers of wrench and joint numbers: fast when proven equal to `decode`.

    Args:
        decode: the bag's decoder, (topic, raw) -> message object.
    """

    KINDS: dict[str, tuple[Callable[[bytes], Any], Callable[[Any], Any]]] = {
        "wrench": (wrench, _slow_wrench),
        "joint_state": (joint_state, _slow_joint_state),
        "image": (image_data, _slow_image_data),
    }

    def __init__(self, decode: Callable[[str, bytes], Any]) -> None:
        self._decode = decode
        self._fast_ok: dict[str, bool] = {}

    def read(self, kind: str, topic: str, raw: bytes) -> Any:
        """The numbers of one message (`KINDS`: "wrench" or "joint_state")."""
        fast, slow = self.KINDS[kind]
        ok = self._fast_ok.get(topic)
        if ok is None:
            reference = slow(self._decode(topic, raw))
            try:
                ok = _same(fast(raw), reference)
            except (RecordingError, ValueError, struct.error, UnicodeDecodeError):
                ok = False
            if not ok:
                log.warning("%s: the fast %s reader disagrees; using the decoder", topic, kind)
            self._fast_ok[topic] = ok
            return reference
        return fast(raw) if ok else slow(self._decode(topic, raw))
