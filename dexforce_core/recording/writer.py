"""`RecordingWriter`: frames -> one crash-safe MCAP recording.

The file is written as `<path>.partial`; chunks close on size or every
`flush_interval_s` of wall time and go to the OS, so a killed process loses at most
the last interval (recover with `salvage`). `finish` writes the summary and the arrays
attachment, fsyncs and renames to `<path>` atomically. The interval is checked on each
`write` (no background thread): frames written just before the loop stalls stay
buffered until the next `write`, `finish` or `abort(keep=True)`.

A disk that fails (full, read-only, an I/O error) raises `StorageError` saying how many
frames the partial file holds; the writer then refuses further frames, and `abort`
(which never raises) closes the file, keeping what reached the disk for `salvage`.
"""

from __future__ import annotations

import errno
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO

import numpy as np

from dexforce_core.errors import ConfigError, RecordingError, StorageError
from dexforce_core.kinds import OutcomeLabel
from dexforce_core.recording import array_cache
from dexforce_core.recording import topics as tp
from dexforce_core.recording.chunks import ChunkedMcapWriter
from dexforce_core.recording.encode import frame_messages, image_message
from dexforce_core.recording.events import Annotation, to_ns
from dexforce_core.recording.frame import Frame, FrameLayout
from dexforce_core.recording.meta import (
    METADATA_NAME,
    PARTIAL_METADATA_NAME,
    RecordingMeta,
    metadata_record,
)
from dexforce_core.recording.paths import SUFFIX, partial_path_for, publish
from dexforce_core.recording.scene_files import check_assets, compile_scene, media_type
from dexforce_core.recording.scene_models import scene_models_message
from dexforce_core.validate import choice, finite_float

if TYPE_CHECKING:
    import mujoco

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
        scene_assets: the files `scene_xml` names (path as the MJCF resolves it -> bytes),
            each stored as an attachment of that name, so the recording compiles alone
            (see `scene_files`). Without them the MJCF is stored as given.
        chunk_size: bytes of JSON after which a chunk is closed (4 KiB..64 MiB).
        flush_interval_s: wall-time seconds after which open chunks are closed and flushed.
        image_format: "jpeg" or "png" for /camera/wrist.

    Raises:
        ConfigError: invalid argument, `path` exists, a partial file is in the way, or
            `scene_xml` does not compile from `scene_assets`.
    """

    def __init__(
        self,
        path: Path | str,
        meta: RecordingMeta,
        *,
        joint_names: Sequence[str],
        scene_xml: str | None = None,
        scene_assets: Mapping[str, bytes] | None = None,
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
        assets, self._scene_model = _check_scene(scene_xml, scene_assets)
        try:
            self._file = open(self.partial_path, "xb")  # noqa: SIM115 - closed in finish/abort
        except FileExistsError:
            raise ConfigError(
                f"{self.partial_path} exists (an unfinished recording): salvage or delete it"
            ) from None
        except OSError as exc:
            raise StorageError(f"cannot create {self.partial_path}: {_why(exc)}") from exc
        try:
            self._out = ChunkedMcapWriter(
                self._file, chunk_size=chunk_size, flush_interval_s=flush_interval_s
            )
            # Under its own name: a finished file holds one `dexforce` record (the final one).
            self._out.add_metadata(PARTIAL_METADATA_NAME, metadata_record(meta, self.joint_names))
            if scene_xml is not None:
                self._out.add_attachment(tp.SCENE_ATTACHMENT, "application/xml", scene_xml.encode())
            for name, data in assets.items():
                self._out.add_attachment(name, media_type(name), data)
        except OSError as exc:  # nothing worth keeping was written yet
            _close_quietly(self._file)
            self.partial_path.unlink(missing_ok=True)
            raise StorageError(f"cannot start {self.path}: {_why(exc)}; nothing was kept") from exc
        self._failed: StorageError | None = None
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
        first = self._layout is None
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
        messages = frame_messages(row, self._layout, self.meta.k_f)
        if image is not None:
            messages.append((tp.CAMERA, image_message(t, image, self._image_format)))
        try:
            if first:
                self._add_scene_models(t_ns)
            for topic, data in messages:
                self._out.add(topic, t_ns, data)
            self._out.maybe_flush()
        except OSError as exc:
            raise self._disk_failed(exc, f"write the frame at t={t:.3f} s") from exc
        if image is not None:
            self._image_t.append(t_ns / 1e9)
        self._rows.append(row)
        self._last_t = t

    def _add_scene_models(self, t_ns: int) -> None:
        """/scene/models, once, at the first frame: the frames /tf will carry are known."""
        if self._scene_model is None or self._layout is None:
            return
        frames = {n: n for n in self._layout.links}
        frames |= {n: tp.OBJECT_FRAME_PREFIX + n for n in self._layout.objects}
        message = scene_models_message(self._scene_model, frames, t_ns)
        if message is not None:
            self._out.add(tp.SCENE_MODELS, t_ns, message)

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
        try:
            self._out.add_metadata(METADATA_NAME, metadata_record(self.meta, self.joint_names))
            self._out.add_attachment(
                array_cache.ATTACHMENT_NAME, array_cache.MEDIA_TYPE, array_cache.pack(arrays)
            )
            self._out.finish()
            self._file.close()
        except OSError as exc:
            raise self._disk_failed(exc, "finish") from exc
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
            if keep and self._failed is None:
                self._out.flush()
        except OSError as exc:  # the disk failed now: what reached it stays for salvage
            log.warning("%s: the last frames were not flushed: %s", self.partial_path, _why(exc))
        finally:
            _close_quietly(self._file)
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
        if self._failed is not None:
            raise StorageError(f"the writer stopped when the disk failed: {self._failed}")
        if not self._open:
            raise RecordingError(f"{self.path}: the writer is finished or aborted")

    def _disk_failed(self, exc: OSError, doing: str) -> StorageError:
        """The error to raise when the disk failed; later frames are refused."""
        self._failed = StorageError(
            f"{self.path}: cannot {doing}: {_why(exc)}. The recording stopped after "
            f"{self.n_frames} frames; what reached the disk is kept in {self.partial_path.name} "
            f"(salvage turns it into a recording, as the next server start does)"
        )
        return self._failed


def _why(exc: OSError) -> str:
    """`No space left on device (ENOSPC)` for an OSError with an errno."""
    code = errno.errorcode.get(exc.errno or -1)
    return f"{exc.strerror or exc}" + (f" ({code})" if code else "")


def _close_quietly(file: BinaryIO) -> None:
    """Close `file`; closing flushes Python's buffer, which fails again on a full disk."""
    try:
        file.close()
    except OSError as exc:
        log.warning("closing %s lost its last buffered bytes: %s", file.name, _why(exc))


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


def _check_scene(
    scene_xml: str | None, scene_assets: Mapping[str, bytes] | None
) -> tuple[dict[str, bytes], mujoco.MjModel | None]:
    """(checked assets, compiled scene for /scene/models). With assets, the scene must
    compile from them alone; without, a scene that does not compile gets no models."""
    if scene_assets is not None and scene_xml is None:
        raise ConfigError("scene_assets were given without scene_xml")
    if scene_xml is None:
        return {}, None
    assets = {} if scene_assets is None else check_assets(scene_assets)
    try:
        return assets, compile_scene(scene_xml, assets)
    except RecordingError as exc:
        if scene_assets is not None:
            raise ConfigError(f"scene_xml with scene_assets: {exc}") from None
        log.warning("%s; the recording gets no /scene/models (pass scene_assets)", exc)
        return assets, None


def _check_image(image: object) -> np.ndarray:
    arr = np.asarray(image)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] != 3 or 0 in arr.shape:
        raise ConfigError(f"image must be (H, W, 3) uint8, got {arr.dtype} {arr.shape}")
    return np.ascontiguousarray(arr)
