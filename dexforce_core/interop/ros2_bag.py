"""Reading ROS 2 bags: a ROS 2 MCAP file (`ros2_mcap`: mcap + mcap-ros2-support) or a
rosbag2 folder (rosbags), as one stream of raw messages that are decoded on demand.

`open_bag(path)` -> `Bag`: `topics` (name -> `TopicInfo`), `messages(topics)` yields
(topic, log time ns, raw CDR bytes) in the order of the file (a recorder writes in log
time order), `decode(topic, raw)` turns one message into an object with the ROS field
names as attributes, `stamp_ns(raw)` reads a stamped message's `header.stamp` from its
CDR bytes without decoding the rest.

Decoding on demand is what makes a long bag fast: the import reads every header stamp
but decodes only the samples it interpolates between (about 2 of every 17 messages of a
500 Hz wrench topic at 30 Hz).

Every failure reading the file becomes a `RecordingError` naming it. A truncated or
corrupt MCAP (or an unreadable part of a rosbag2 folder) is read up to the damage:
`Bag.damage` then says where and why, so the caller can salvage what came before.
"""

from __future__ import annotations

import abc
import contextlib
import hashlib
import importlib
import logging
import struct
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from dexforce_core.errors import ConfigError, DexForceError, NotFoundError, RecordingError

log = logging.getLogger(__name__)

MCAP_MAGIC = b"\x89MCAP0\r\n"
ROSBAG2_METADATA = "metadata.yaml"
EXTRA_HINT = "install the ros2 extra: pip install 'dexforce-studio[ros2]'"
Message = tuple[str, int, bytes]
"""(topic, log time ns, raw CDR bytes)."""


class Ros2Unavailable(DexForceError):
    """The optional ROS 2 libraries (rosbags, mcap-ros2-support) are not installed."""


def require(module: str) -> ModuleType:
    """Import one of the ROS 2 extra's modules, or say how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise Ros2Unavailable(
            f"ROS 2 support needs {module.split('.')[0]} ({exc}); {EXTRA_HINT}"
        ) from None


@dataclass(frozen=True)
class TopicInfo:
    """A topic of a bag: its ROS message type (`pkg/msg/Name`) and message count."""

    msgtype: str
    count: int


def stamp_ns(raw: bytes, first_field_offset: int = 0) -> int:
    """`header.stamp` (ns) of a CDR message whose first field is a std_msgs/Header.

    `first_field_offset` skips that many payload bytes first (4 for a TFMessage: the
    stamp of its first transform follows the array length). CDR's 4-byte encapsulation
    header says the byte order (odd representation id: little-endian)."""
    if len(raw) < 12 + first_field_offset or raw[0] != 0 or raw[1] not in (0, 1, 6, 7):
        raise RecordingError(f"not a plain CDR message (header {raw[:4].hex()})")
    order = "<" if raw[1] & 1 else ">"
    sec, nsec = struct.unpack_from(order + "iI", raw, 4 + first_field_offset)
    return sec * 1_000_000_000 + nsec


class Bag(abc.ABC):
    """An open ROS 2 bag; a context manager (closes the file)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.topics: dict[str, TopicInfo] = {}
        self.damage: str | None = None

    @abc.abstractmethod
    def messages(self, topics: Collection[str]) -> Iterator[Message]:
        """Messages of `topics` in file order; stops at damage (see `damage`)."""

    @abc.abstractmethod
    def decode(self, topic: str, raw: bytes) -> Any:
        """One message of `topic` as an object (RecordingError when it cannot be)."""

    @abc.abstractmethod
    def fraction_read(self) -> float:
        """How far `messages` has got through the bag, 0..1 (for progress)."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the file (idempotent)."""

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_bag(path: Path | str) -> Bag:
    """Open a ROS 2 MCAP file or a rosbag2 folder (or its metadata.yaml).

    Raises:
        NotFoundError: no such file or folder.
        RecordingError: it is not a ROS 2 bag, or it cannot be read.
        Ros2Unavailable: the ros2 extra is not installed.
    """
    path = Path(path)
    if not path.exists():
        raise NotFoundError(f"no such file or folder: {path}")
    if path.is_file() and path.name == ROSBAG2_METADATA:
        path = path.parent
    if path.is_dir():
        if not (path / ROSBAG2_METADATA).is_file():
            raise RecordingError(
                f"{path} is a folder without {ROSBAG2_METADATA}: not a rosbag2 recording"
            )
        return Rosbag2Bag(path)
    with open(path, "rb") as fh:
        head = fh.read(len(MCAP_MAGIC))
    if head == MCAP_MAGIC:
        from dexforce_core.interop.ros2_mcap import McapBag

        return McapBag(path)
    if path.suffix == ".db3":
        raise RecordingError(
            f"{path} is one part of a rosbag2 recording: give its folder (with {ROSBAG2_METADATA})"
        )
    raise RecordingError(
        f"{path} is not a ROS 2 bag: expected an MCAP file (it starts with the MCAP magic "
        f"bytes) or a rosbag2 folder (with {ROSBAG2_METADATA})"
    )


def sha256_of(path: Path | str) -> str | dict[str, str]:
    """SHA-256 (hex) of a file, or of every file of a folder (name -> hex)."""
    path = Path(path)
    if path.is_dir():
        return {p.name: _sha256(p) for p in sorted(path.iterdir()) if p.is_file()}
    return _sha256(path)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class Rosbag2Bag(Bag):
    """A rosbag2 folder (sqlite3 or mcap storage), through rosbags' AnyReader."""

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        highlevel = require("rosbags.highlevel")
        try:
            self._reader = highlevel.AnyReader([path])
            self._reader.open()
        except Exception as exc:
            raise RecordingError(f"{path}: cannot open the rosbag2 recording: {exc}") from None
        self._types = {c.topic: c.msgtype for c in self._reader.connections}
        counts: dict[str, int] = {}
        for c in self._reader.connections:
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        self.topics = {t: TopicInfo(m, counts[t]) for t, m in self._types.items()}
        self._start, self._end = self._reader.start_time, self._reader.end_time
        self._at = self._start

    def messages(self, topics: Collection[str]) -> Iterator[Message]:
        self.damage = None
        wanted = [c for c in self._reader.connections if c.topic in set(topics)]
        if not wanted:
            return
        try:
            for connection, t_ns, raw in self._reader.messages(connections=wanted):
                self._at = t_ns
                yield connection.topic, t_ns, bytes(raw)
        except Exception as exc:  # a damaged storage file
            self.damage = f"read stopped at log time {self._at} ns: {type(exc).__name__}: {exc}"
            log.warning("%s: %s", self.path, self.damage)

    def decode(self, topic: str, raw: bytes) -> Any:
        try:
            return self._reader.deserialize(raw, self._types[topic])
        except Exception as exc:
            raise RecordingError(f"{self.path}: cannot decode a {topic} message: {exc}") from None

    def fraction_read(self) -> float:
        span = max(self._end - self._start, 1)
        return min(max((self._at - self._start) / span, 0.0), 1.0)

    def close(self) -> None:
        with contextlib.suppress(Exception):  # already closed
            self._reader.close()


def check_topic(bag: Bag, topic: str, msgtype: str, what: str) -> TopicInfo:
    """The bag's `topic`, which must carry `msgtype`; ConfigError naming what is wrong."""
    info = bag.topics.get(topic)
    if info is None:
        same = sorted(t for t, i in bag.topics.items() if i.msgtype == msgtype)
        raise ConfigError(
            f"the map's {what} topic {topic} is not in {bag.path.name}; "
            f"its {msgtype} topics: {', '.join(same) or 'none'}"
        )
    if info.msgtype != msgtype:
        raise ConfigError(
            f"the map's {what} topic {topic} carries {info.msgtype or 'no schema'}; "
            f"it must be {msgtype}"
        )
    return info
