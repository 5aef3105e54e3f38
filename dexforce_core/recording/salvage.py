"""Recover the complete messages of a `.partial` recording into a valid indexed file.

A writer killed mid-recording leaves `<id>.mcap.partial` with every chunk it flushed
(at most `flush_interval_s` of wall time is lost). `salvage` reads it record by record
(`mcap.stream_reader.StreamReader`, chunk CRCs checked) up to the first incomplete or
corrupt record, keeps the frames that every per-frame topic reached, and writes
`<id>.mcap` labelled `meta.extra["salvaged"] = True`.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

from mcap.records import Attachment, Channel, Message, Metadata
from mcap.stream_reader import StreamReader

from dexforce_core.errors import DexForceError, RecordingError
from dexforce_core.recording import topics as tp
from dexforce_core.recording.contract import joint_names as record_joint_names
from dexforce_core.recording.decode import Message as TopicMessage
from dexforce_core.recording.decode import decode_arrays
from dexforce_core.recording.events import to_ns
from dexforce_core.recording.guard import read_guard
from dexforce_core.recording.meta import METADATA_NAME, PARTIAL_METADATA_NAME, RecordingMeta
from dexforce_core.recording.paths import PARTIAL_SUFFIX, SUFFIX, final_path_for
from dexforce_core.recording.rewrite import TMP_SUFFIX, replace_atomically, write_recording
from dexforce_core.recording.scene_files import RESERVED

log = logging.getLogger(__name__)
_PER_FRAME = (*tp.STATE_TOPICS, tp.TF, tp.SCENE)
_METADATA_NAMES = (METADATA_NAME, PARTIAL_METADATA_NAME)


def salvage(partial_path: Path | str) -> Path:
    """Turn `<id>.mcap.partial` into `<id>.mcap`; returns the new path.

    The partial file is removed once the recording is safely renamed into place.

    Raises:
        RecordingError: nothing recoverable (no metadata or no complete frame), or the
            final name exists already (nothing stored is overwritten).
    """
    partial = Path(partial_path)
    final = final_path_for(partial)
    if final.exists():
        raise RecordingError(f"{final} exists; not overwriting it with the salvage of {partial}")
    with read_guard(partial, "salvage"):
        record, scene_xml, assets, messages = _scan(partial)
        if record is None:
            raise RecordingError(f"no {METADATA_NAME!r} metadata record survived")
        meta = RecordingMeta.from_record(record)
        joints = record_joint_names(record)
        arrays = decode_arrays(messages, meta.fingers, joints, strict=False)
        kept = {to_ns(float(t)) for t in arrays["t"]}
        last = max(kept)
        messages = [m for m in messages if (m[1] in kept if m[0] in _PER_FRAME else m[1] <= last)]
        if "image_t" in arrays:
            arrays["image_t"] = arrays["image_t"][arrays["image_t"] <= last / 1e9]
        meta = replace(meta, extra={**meta.extra, "salvaged": True})
        replace_atomically(
            final,
            lambda tmp: write_recording(
                tmp, meta, joints, scene_xml, messages, arrays, scene_assets=assets
            ),
        )
    partial.unlink()
    log.warning("salvaged %s: %d frames up to t=%.3f s", final, len(arrays["t"]), arrays["t"][-1])
    return final


def _scan(
    partial: Path,
) -> tuple[dict[str, str] | None, str | None, dict[str, bytes], list[TopicMessage]]:
    """(metadata record, scene xml, scene assets, [(topic, log ns, data)]) of every
    complete record before the first incomplete or corrupt one. The metadata is the final `dexforce`
    record if the writer got that far, else its start-of-recording copy."""
    records: dict[str, dict[str, str]] = {}
    scene_xml = None
    assets: dict[str, bytes] = {}
    channels: dict[int, str] = {}
    messages: list[tuple[str, int, bytes]] = []
    with open(partial, "rb") as f:
        try:
            for rec in StreamReader(f, validate_crcs=True).records:
                if isinstance(rec, Channel) and rec.topic in tp.TOPICS:
                    channels[rec.id] = rec.topic
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    messages.append((channels[rec.channel_id], rec.log_time, rec.data))
                elif isinstance(rec, Metadata) and rec.name in _METADATA_NAMES:
                    records[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Attachment) and rec.name == tp.SCENE_ATTACHMENT:
                    scene_xml = rec.data.decode()
                elif isinstance(rec, Attachment) and rec.name not in RESERVED:
                    assets[rec.name] = rec.data
        except Exception as exc:  # the cut (or corruption): keep what came before
            log.info("%s: stopped reading at %s: %s", partial, type(exc).__name__, exc)
    record = records.get(METADATA_NAME, records.get(PARTIAL_METADATA_NAME))
    return record, scene_xml, assets, messages


def salvage_dir(root: Path | str) -> list[Path]:
    """Salvage every `*.mcap.partial` under `root` (recursively) and delete temp files
    left by an interrupted `annotate` or `salvage`. Unrecoverable partial files are
    logged and left in place. Returns the salvaged recordings' paths."""
    root = Path(root)
    for tmp in root.rglob(f".*{SUFFIX}.*{TMP_SUFFIX}"):
        log.warning("removing %s, left by an interrupted rewrite", tmp)
        tmp.unlink(missing_ok=True)
    out = []
    for partial in sorted(root.rglob(f"*{SUFFIX}{PARTIAL_SUFFIX}")):
        try:
            out.append(salvage(partial))
        except DexForceError as exc:
            log.error("cannot salvage %s: %s", partial, exc)
    return out
