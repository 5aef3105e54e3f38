"""`RecordingWriter`: frames -> one crash-safe MCAP recording.

The file is written as `<path>.partial`; chunks close on size or every
`flush_interval_s` of wall time and go to the OS, so a killed process loses at most
the last interval (recover with `salvage`). `finish` writes the summary and the arrays
attachment, fsyncs and renames to `<path>` atomically. The interval is checked on each
`write` (no background thread): frames written just before the loop stalls stay
buffered until the next `write`, `finish` or `abort(keep=True)`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from dexforce_core.errors import ConfigError, RecordingError
from dexforce_core.kinds import OutcomeLabel
from dexforce_core.recording import array_cache
from dexforce_core.recording import topics as tp
from dexforce_core.recording.chunks import ChunkedMcapWriter
from dexforce_core.recording.encode import frame_messages, image_message
from dexforce_core.recording.events import Annotation, to_ns
from dexforce_core.recording.frame import Frame, FrameLayout
from dexforce_core.recording.meta import METADATA_NAME, RecordingMeta, metadata_record
from dexforce_core.recording.paths import SUFFIX, partial_path_for, publish
from dexforce_core.validate import choice, finite_float

log = logging.getLogger(__name__)

IMAGE_FORMATS = ("jpeg", "png")
MIN_CHUNK_SIZE, MAX_CHUNK_SIZE = 4 * 1024, 64 * 1024 * 1024


class RecordingWriter:
    """Writes one recording; a context manager (finishes on exit, keeps the partial on error).

    Args:
        path: final file name, `<id>.mcap`; must not exist (recordings are never overwritten).
        meta: what the recording is; `meta.fingers` fixes the finger order of every array.
        joint_names: hand joint names, the order of `Frame.q`, `qd`, `tau` (J,).
        scene_xml: compiled scene MJCF, stored as attachment "scene.xml".
        chunk_size: bytes of JSON after which a chunk is closed (4 KiB..64 MiB).
        flush_interval_s: wall-time seconds after which open chunks are closed and flushed.
        image_format: "jpeg" or "png" for /camera/wrist.

    Raises:
        ConfigError: invalid argument, `path` exists, or a partial file is in the way.
    """

    def __init__(
        self,
        path: Path | str,
        meta: RecordingMeta,
        *,
        joint_names: Sequence[str],
        scene_xml: str | None = None,
        chunk_size: int = 128 * 1024,
        flush_interval_s: float = 1.0,
        image_format: str = "jpeg",
    ) -> None:
        self.path = Path(path)
        self.partial_path = partial_path_for(self.path)
        self.meta = meta
        self.joint_names = _check_args(self.path, meta, joint_names, scene_xml, chunk_size)
        finite_float("flush_interval_s", flush_interval_s, lo=1e-3)
        self._image_format = choice("image format", image_format, IMAGE_FORMATS)
        try:
            self._file = open(self.partial_path, "xb")  # noqa: SIM115 - closed in finish/abort
        except FileExistsError:
            raise ConfigError(
                f"{self.partial_path} exists (an unfinished recording): salvage or delete it"
            ) from None
        self._out = ChunkedMcapWriter(
            self._file, chunk_size=chunk_size, flush_interval_s=flush_interval_s
        )
        self._out.add_metadata(METADATA_NAME, metadata_record(meta, self.joint_names))
        if scene_xml is not None:
            self._out.add_attachment(tp.SCENE_ATTACHMENT, "application/xml", scene_xml.encode())
        self._layout: FrameLayout | None = None
        self._rows = array_cache.ColumnBuffer()
        self._image_t: list[float] = []
        self._last_t = -math.inf
        self._open = True

    @property
    def n_frames(self) -> int:
        """Frames written so far."""
        return len(self._rows)

    def write(self, frame: Frame) -> None:
        """Append one frame (t strictly increasing, >= 0). Raises ConfigError on bad input."""
        self._check_open()
        if self._layout is None:
            self._layout = FrameLayout.of_frame(frame, self.meta.fingers, self.joint_names)
        row = self._layout.row(frame)
        t = float(row["t"])
        if not t > self._last_t or t < 0:
            raise ConfigError(
                f"frame time t={t} must be >= 0 and after the previous {self._last_t}"
            )
        image = None if frame.image is None else _check_image(frame.image)
        t_ns = to_ns(t)
        for topic, data in frame_messages(row, self._layout, self.meta.k_f):
            self._out.add(topic, t_ns, data)
        if image is not None:
            self._out.add(tp.CAMERA, t_ns, image_message(t, image, self._image_format))
            self._image_t.append(t_ns / 1e9)
        self._rows.append(row)
        self._last_t = t
        self._out.maybe_flush()

    def add_event(
        self, t0: float, t1: float, label: str, notes: str = "", kind: str = "annotation"
    ) -> None:
        """Add a `foxglove.Event` on /events over [t0, t1] s (see `Annotation`)."""
        self._check_open()
        event = Annotation(t0, t1, label, notes, kind)
        self._out.add(tp.EVENTS, event.log_time_ns, event.to_message())

    def finish(
        self,
        success: OutcomeLabel | None = None,
        reason: str | None = None,
        extra: dict | None = None,
    ) -> Path:
        """Label the outcome (if given), add `extra` to the metadata's extras (what is
        only known at the end), close, fsync and rename to `path`; returns `path`.

        Raises:
            ConfigError: invalid label or extras, or no frame was written (use `abort`).
        """
        self._check_open()
        if self._layout is None or self.n_frames == 0:
            raise ConfigError(f"{self.path}: no frame written; call abort() to discard")
        if success is not None or reason is not None or extra:
            self.meta = replace(
                self.meta,
                success=self.meta.success if success is None else success,
                outcome_reason=self.meta.outcome_reason if reason is None else reason,
                extra={**self.meta.extra, **(extra or {})},
            )
        arrays = self._layout.split_poses(self._rows.arrays())
        if self._image_t:
            arrays["image_t"] = np.array(self._image_t)
        self._out.add_metadata(METADATA_NAME, metadata_record(self.meta, self.joint_names))
        self._out.add_attachment(
            array_cache.ATTACHMENT_NAME, array_cache.MEDIA_TYPE, array_cache.pack(arrays)
        )
        self._out.finish()
        self._file.close()
        self._open = False
        publish(self.partial_path, self.path)
        log.info("recorded %s (%d frames)", self.path, self.n_frames)
        return self.path

    def abort(self, *, keep: bool = False) -> None:
        """Stop writing. keep=False deletes the partial file; keep=True flushes and leaves it
        for `salvage` (what `__exit__` does when the block raised). Idempotent."""
        if not self._open:
            return
        self._open = False
        try:
            if keep:
                self._out.flush()
        finally:
            self._file.close()
            if not keep:
                self.partial_path.unlink(missing_ok=True)

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, exc_type: type | None, exc: object, tb: object) -> None:
        if exc_type is not None:
            self.abort(keep=True)
        elif self._open:
            self.finish()

    def _check_open(self) -> None:
        if not self._open:
            raise RecordingError(f"{self.path}: the writer is finished or aborted")


def _check_args(
    path: Path,
    meta: RecordingMeta,
    joint_names: Sequence[str],
    scene_xml: str | None,
    chunk_size: int,
) -> tuple[str, ...]:
    # Checked at run time too: the values may come from untrusted callers.
    if not isinstance(meta, RecordingMeta):
        raise ConfigError(f"meta must be a RecordingMeta, got {type(meta).__name__}")
    if not path.name.endswith(SUFFIX) or path.name == SUFFIX:
        raise ConfigError(f"recording path must be <id>{SUFFIX}, got {path}")
    if path.exists():
        raise ConfigError(f"{path} exists; recordings are never overwritten")
    names = tuple(joint_names) if not isinstance(joint_names, str) else ()
    if (
        not names
        or not all(isinstance(n, str) and n for n in names)
        or len(set(names)) < len(names)
    ):
        raise ConfigError(f"joint_names must be unique non-empty strings, got {joint_names!r}")
    if scene_xml is not None and not isinstance(scene_xml, str):
        raise ConfigError(
            f"scene_xml must be a string (MJCF) or None, got {type(scene_xml).__name__}"
        )
    if not isinstance(chunk_size, int) or not MIN_CHUNK_SIZE <= chunk_size <= MAX_CHUNK_SIZE:
        raise ConfigError(
            f"chunk_size={chunk_size!r} out of range; "
            f"allowed: [{MIN_CHUNK_SIZE}, {MAX_CHUNK_SIZE}] bytes"
        )
    return names


def _check_image(image: object) -> np.ndarray:
    arr = np.asarray(image)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] != 3 or 0 in arr.shape:
        raise ConfigError(f"image must be (H, W, 3) uint8, got {arr.dtype} {arr.shape}")
    return np.ascontiguousarray(arr)
