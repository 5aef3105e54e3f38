"""Writing a whole recording at once (salvage, annotate) and publishing it atomically."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from dexforce_core.recording import array_cache
from dexforce_core.recording import topics as tp
from dexforce_core.recording.chunks import ChunkedMcapWriter
from dexforce_core.recording.decode import Message
from dexforce_core.recording.meta import METADATA_NAME, RecordingMeta, metadata_record
from dexforce_core.recording.paths import publish
from dexforce_core.recording.scene_files import media_type

TMP_SUFFIX = ".tmp"


def write_recording(
    dest: Path,
    meta: RecordingMeta,
    joint_names: Sequence[str],
    scene_xml: str | None,
    messages: Iterable[Message],
    arrays: dict[str, np.ndarray],
    chunk_size: int = 128 * 1024,
    scene_assets: Mapping[str, bytes] | None = None,
) -> None:
    """Write a complete, indexed recording to `dest` (which must not exist) and fsync it.

    `messages` are (topic, log time ns, JSON bytes), each topic's in time order;
    `scene_assets` the files the scene MJCF names (see `scene_files`)."""
    with open(dest, "xb") as f:
        out = ChunkedMcapWriter(f, chunk_size=chunk_size)
        out.add_metadata(METADATA_NAME, metadata_record(meta, joint_names))
        if scene_xml is not None:
            out.add_attachment(tp.SCENE_ATTACHMENT, "application/xml", scene_xml.encode())
        for name, data in (scene_assets or {}).items():
            out.add_attachment(name, media_type(name), data)
        for topic, t_ns, data in messages:
            out.add(topic, t_ns, data)
        out.add_attachment(
            array_cache.ATTACHMENT_NAME, array_cache.MEDIA_TYPE, array_cache.pack(arrays)
        )
        out.finish()


def temp_path_for(final: Path) -> Path:
    """A hidden temp name next to `final` (same folder, so the rename is atomic)."""
    return final.with_name(f".{final.name}.{os.getpid()}{TMP_SUFFIX}")


def replace_atomically(final: Path, write: Callable[[Path], None]) -> None:
    """Run `write(tmp)` then rename tmp over `final`; on any failure delete tmp and re-raise,
    so `final` is either the old file or the complete new one, never a mix."""
    tmp = temp_path_for(final)
    try:
        write(tmp)
        publish(tmp, final)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
