"""`RecordingReader`: one recording -> metadata, numpy arrays, frames and images.

Arrays come from the arrays attachment when present (milliseconds), else from decoding
the topics. `validate=True` is for untrusted files (uploads): it checks every byte
(`integrity`), the topic contract, samples of each topic against its JSON Schema, and
that the arrays attachment agrees with the topics. Every failure while reading raises
`RecordingError`; bad arguments raise `ConfigError`.
"""

from __future__ import annotations

import base64
import io
import json
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import BinaryIO

import numpy as np
from mcap.reader import make_reader
from mcap.records import Attachment, McapRecord, Metadata
from mcap.stream_reader import StreamReader
from PIL import Image

from dexforce_core.errors import RecordingError
from dexforce_core.recording import array_cache, contract
from dexforce_core.recording import topics as tp
from dexforce_core.recording.decode import Message, decode_arrays
from dexforce_core.recording.events import Annotation, to_ns
from dexforce_core.recording.frame import Frame, FrameLayout
from dexforce_core.recording.guard import read_guard
from dexforce_core.recording.integrity import check_integrity
from dexforce_core.recording.meta import METADATA_NAME, RecordingMeta
from dexforce_core.recording.scene_files import RESERVED
from dexforce_core.validate import finite_float

MAX_IMAGE_PIXELS = 4096 * 4096
"""Largest wrist image `image_at` decodes (guards against decompression bombs in uploads)."""


class RecordingReader:
    """Reads one recording; a context manager (closes the file). Thread-safe.

    Attributes:
        path: the file.
        meta: the last `dexforce` metadata record.
        joint_names: (J,) names, the order of "q", "qd", "tau".
        scene_xml: the compiled scene MJCF, or None.
    """

    def __init__(self, path: Path | str, *, validate: bool = False) -> None:
        self.path = Path(path)
        self._lock = threading.RLock()
        self._arrays: dict[str, np.ndarray] | None = None
        with read_guard(self.path, "open recording"):
            self._file: BinaryIO
            if validate:
                data = self.path.read_bytes()
                check_integrity(data)
                self._file = io.BytesIO(data)
            else:
                self._file = open(self.path, "rb")  # noqa: SIM115 - closed by close()
            try:
                self._open(validate)
            except BaseException:
                self._file.close()
                raise

    def _open(self, validate: bool) -> None:
        self._mcap = make_reader(self._file, validate_crcs=validate)
        summary = self._mcap.get_summary()
        if summary is None:
            raise RecordingError("no summary section (an unfinished recording? salvage it)")
        self._summary = summary
        self._counts = contract.check_summary(summary)
        record = self._read_record(contract.last_index(summary.metadata_indexes, METADATA_NAME))
        if not isinstance(record, Metadata):
            raise RecordingError(f"no {METADATA_NAME!r} metadata record")
        self.meta = RecordingMeta.from_record(record.metadata)
        self.joint_names = contract.joint_names(record.metadata)
        scene = self._read_record(
            contract.last_index(summary.attachment_indexes, tp.SCENE_ATTACHMENT)
        )
        self.scene_xml = scene.data.decode() if isinstance(scene, Attachment) else None
        if validate:
            self._arrays = self._validated_arrays()
            self._layout = self._check(self._arrays)

    # -- arrays and frames -------------------------------------------------------------

    def arrays(self) -> dict[str, np.ndarray]:
        """Every per-frame array, read-only, loaded once (T frames, n fingers, J joints).

        Keys: "t" (T,) s; "x_o", "f", "moment" (T, n, 3) m, N, N m; "contact" (T, n) bool;
        "q", "qd", "tau" (T, J); "targets", "operator" (T, n, 3) m when recorded;
        "objects/<name>/pos" (T, 3) m, "objects/<name>/quat" (T, 4) wxyz;
        "links/<name>/pos", "links/<name>/quat" likewise (hand links of /tf);
        "image_t" (K,) s, times of the wrist images, when there are images.
        """
        with self._lock:
            if self._arrays is None:
                with read_guard(self.path, "load arrays"):
                    arrays = self._load_arrays()
                    self._layout = self._check(arrays)
                    self._arrays = arrays
            return dict(self._arrays)

    @property
    def times(self) -> np.ndarray:
        """(T,) s, sim times of the frames (of /hand/fingertips)."""
        return self.arrays()["t"]

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        t = self.times
        return float(t[-1] - t[0])

    @property
    def trim(self) -> tuple[float, float] | None:
        """The (t0, t1) s range `annotate(trim=...)` asked consumers to keep, or None."""
        trim = self.meta.extra.get("trim")
        return None if trim is None else (float(trim[0]), float(trim[1]))

    def frame_at(self, t: float) -> Frame:
        """The frame at or before `t` s (the first frame if `t` is earlier); no image
        (see `image_at`). Served from `arrays()`: microseconds after the first call."""
        t = finite_float("t", t)
        arrays = self.arrays()
        i = max(int(np.searchsorted(arrays["t"], t, side="right")) - 1, 0)
        return self._layout.frame(arrays, i)

    @property
    def has_images(self) -> bool:
        """Whether /camera/wrist has messages."""
        return self._counts.get(tp.CAMERA, 0) > 0

    def image_at(self, t: float) -> np.ndarray | None:
        """The (H, W, 3) uint8 wrist image nearest `t` s, or None without images.

        Reads only the chunk that holds it (MCAP chunk index, time-windowed query)."""
        t = finite_float("t", t)
        image_t = self.arrays().get("image_t")
        if image_t is None or len(image_t) == 0:
            return None
        t_ns = to_ns(float(image_t[_nearest(image_t, np.array([t]))[0]]))
        with self._lock, read_guard(self.path, f"read the image at {t} s"):
            for _, _, message in self._mcap.iter_messages(
                topics=[tp.CAMERA], starting_at=t_ns, ending_at=t_ns, log_time_order=False
            ):
                return _decode_image(message.data)
        raise RecordingError(f"{self.path}: no {tp.CAMERA} message at {t_ns} ns")

    def images_at(self, times: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The wrist images nearest each of `times` s, as `image_at` picks them, read in one
        pass over /camera/wrist (each image decoded once).

        Returns:
            images (len(times), H, W, 3) uint8 and their times (len(times),) s.

        Raises:
            RecordingError: no images, or images of different sizes.
        """
        image_t = self.arrays().get("image_t")
        if image_t is None or len(image_t) == 0:
            raise RecordingError(f"{self.path} has no wrist images")
        pick = _nearest(image_t, np.asarray(times, dtype=float))
        wanted = {to_ns(float(image_t[i])): i for i in np.unique(pick)}
        decoded: dict[int, np.ndarray] = {}
        for _, t_ns, data in self.messages([tp.CAMERA]):
            if t_ns in wanted and wanted[t_ns] not in decoded:
                decoded[wanted[t_ns]] = _decode_image(data)
        missing = sorted(set(wanted.values()) - set(decoded))
        if missing:
            raise RecordingError(f"{self.path}: no {tp.CAMERA} message at {image_t[missing]} s")
        shapes = {a.shape for a in decoded.values()}
        if len(shapes) > 1:
            raise RecordingError(f"{self.path}: wrist images of several sizes {sorted(shapes)}")
        return np.stack([decoded[i] for i in pick]), image_t[pick]

    def events(self) -> list[Annotation]:
        """The /events annotations, sorted by start time."""
        if self._counts.get(tp.EVENTS, 0) == 0:
            return []
        with self._lock, read_guard(self.path, "read events"):
            found = [
                Annotation.from_message(m.data)
                for _, _, m in self._mcap.iter_messages(topics=[tp.EVENTS], log_time_order=False)
            ]
        return sorted(found, key=lambda a: (a.t0, a.t1))

    def scene_assets(self) -> dict[str, bytes]:
        """The files the scene MJCF names (attachment name -> bytes, see `scene_files`);
        {} for recordings written before they were stored."""
        out: dict[str, bytes] = {}
        with self._lock, read_guard(self.path, "read scene assets"):
            for index in self._summary.attachment_indexes:
                if index.name not in RESERVED:
                    record = self._read_record(index.offset)
                    if isinstance(record, Attachment):
                        out[index.name] = record.data
        return out

    def messages(self, topics: Sequence[str] | None = None) -> Iterator[Message]:
        """(topic, log time ns, JSON bytes) of `topics` (all when None), each topic in time
        order. Holds the reader's lock until the iteration ends."""
        with self._lock, read_guard(self.path, "read messages"):
            for _, channel, m in self._mcap.iter_messages(topics=topics, log_time_order=False):
                yield channel.topic, m.log_time, m.data

    def close(self) -> None:
        """Close the file (idempotent)."""
        self._file.close()

    def __enter__(self) -> RecordingReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals ---------------------------------------------------------------------

    def _read_record(self, offset: int | None) -> McapRecord | None:
        if offset is None:
            return None
        self._file.seek(offset)
        return next(StreamReader(self._file, skip_magic=True).records)

    def _read_arrays_attachment(self, offset: int) -> dict[str, np.ndarray]:
        record = self._read_record(offset)
        if not isinstance(record, Attachment):
            raise RecordingError(f"no {array_cache.ATTACHMENT_NAME!r} attachment at its index")
        return array_cache.unpack(record.data, self._vet_shape)

    def _load_arrays(self) -> dict[str, np.ndarray]:
        index = contract.last_index(self._summary.attachment_indexes, array_cache.ATTACHMENT_NAME)
        if index is not None:
            return self._read_arrays_attachment(index)
        per_frame = [*tp.STATE_TOPICS, tp.TF, tp.CAMERA]
        messages = (
            (ch.topic, m.log_time, m.data)
            for _, ch, m in self._mcap.iter_messages(topics=per_frame, log_time_order=False)
        )
        return _freeze(decode_arrays(messages, self.meta.fingers, self.joint_names, strict=True))

    def _validated_arrays(self) -> dict[str, np.ndarray]:
        messages = [
            (ch.topic, m.log_time, m.data)
            for _, ch, m in self._mcap.iter_messages(log_time_order=False)
        ]
        contract.check_messages(messages)
        decoded = _freeze(decode_arrays(messages, self.meta.fingers, self.joint_names, strict=True))
        index = contract.last_index(self._summary.attachment_indexes, array_cache.ATTACHMENT_NAME)
        if index is not None:
            cached = self._read_arrays_attachment(index)
            contract.check_same(decoded, cached)
        return decoded

    def _vet_shape(self, key: str, shape: tuple[int, ...]) -> None:
        want, _ = contract.expected_shape(key, self.meta.fingers, self.joint_names, self._counts)
        if shape != want:
            raise RecordingError(f"arrays attachment: {key!r} has shape {shape}, expected {want}")

    def _check(self, arrays: dict[str, np.ndarray]) -> FrameLayout:
        contract.check_arrays(arrays, self.meta.fingers, self.joint_names, self._counts)
        return FrameLayout.of_arrays(arrays, self.meta.fingers, self.joint_names)


def read_meta(path: Path | str) -> RecordingMeta:
    """The metadata of the recording at `path` (opens and closes the file)."""
    with RecordingReader(path) as reader:
        return reader.meta


def _nearest(sorted_t: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Index of the element of `sorted_t` nearest each of `t` (the earlier one on a tie)."""
    i = np.searchsorted(sorted_t, t)
    before = np.maximum(i - 1, 0)
    after = np.minimum(i, len(sorted_t) - 1)
    take_before = (i == len(sorted_t)) | ((i > 0) & (t - sorted_t[before] <= sorted_t[after] - t))
    return np.where(take_before, before, after)


def _freeze(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    for a in arrays.values():
        a.flags.writeable = False
    return arrays


def _decode_image(data: bytes) -> np.ndarray:
    msg = json.loads(data)
    with Image.open(io.BytesIO(base64.b64decode(msg["data"], validate=True))) as img:
        if img.format not in ("JPEG", "PNG"):
            raise RecordingError(f"wrist image format {img.format}; allowed: JPEG, PNG")
        if img.width * img.height > MAX_IMAGE_PIXELS:
            raise RecordingError(
                f"wrist image of {img.width}x{img.height} px exceeds {MAX_IMAGE_PIXELS} px"
            )
        return np.asarray(img.convert("RGB"))
