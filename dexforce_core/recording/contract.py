"""Checks that a recording follows the contract: topics, schemas, metadata, array shapes."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence

import jsonschema
import numpy as np
from mcap.summary import Summary

from dexforce_core.errors import RecordingError
from dexforce_core.recording import topics as tp
from dexforce_core.recording.decode import Message, loads
from dexforce_core.recording.events import Annotation

_REQUIRED_KEYS = ("t", "x_o", "f", "moment", "contact", "q", "qd", "tau")


def check_summary(summary: Summary) -> dict[str, int]:
    """Check channels and schemas against `topics.TOPICS`; return message counts per topic."""
    if summary.statistics is None:
        raise RecordingError("no statistics record in the summary")
    counts: dict[str, int] = {}
    for channel in summary.channels.values():
        spec = tp.TOPICS.get(channel.topic)
        if spec is None:
            raise RecordingError(
                f"unknown topic {channel.topic!r}; allowed: {', '.join(tp.TOPICS)}"
            )
        if channel.topic in counts:
            raise RecordingError(f"topic {channel.topic} has two channels")
        schema = summary.schemas.get(channel.schema_id)
        if (
            schema is None
            or schema.name != spec.schema_name
            or schema.encoding != tp.SCHEMA_ENCODING
        ):
            got = "none" if schema is None else f"{schema.name!r} ({schema.encoding})"
            raise RecordingError(
                f"{channel.topic} has schema {got}; "
                f"expected {spec.schema_name!r} ({tp.SCHEMA_ENCODING})"
            )
        if channel.message_encoding != tp.MESSAGE_ENCODING:
            raise RecordingError(
                f"{channel.topic} has message encoding {channel.message_encoding!r}; expected json"
            )
        counts[channel.topic] = summary.statistics.channel_message_counts.get(channel.id, 0)
    missing = [t for t in tp.REQUIRED_TOPICS if counts.get(t, 0) == 0]
    if missing:
        raise RecordingError(f"missing topics {', '.join(missing)} (every recording has them)")
    return counts


def last_index(indexes: Iterable, name: str) -> int | None:
    """File offset of the last metadata/attachment index entry named `name`, or None."""
    offsets = [i.offset for i in indexes if i.name == name]
    return offsets[-1] if offsets else None


def joint_names(record: dict[str, str]) -> tuple[str, ...]:
    """The joint names stored in the `dexforce` metadata record."""
    try:
        names = json.loads(record["joint_names"])
    except (KeyError, ValueError):
        raise RecordingError("metadata has no valid joint_names (JSON list)") from None
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise RecordingError(f"metadata joint_names must be a list of strings, got {names!r}")
    return tuple(names)


def check_messages(messages: Sequence[Message]) -> None:
    """Parse every message that `decode_arrays` does not, and check the first and last
    message of each topic against its JSON Schema."""
    by_topic: dict[str, list[bytes]] = {}
    for topic, _, data in messages:
        by_topic.setdefault(topic, []).append(data)
    for topic, payloads in by_topic.items():
        if topic in (tp.SCENE, tp.CAMERA):
            for data in payloads:
                loads(data)
        elif topic == tp.EVENTS:
            for data in payloads:
                Annotation.from_message(data)
        schema = tp.schema_dict(tp.TOPICS[topic].schema_name)
        for data in {0: payloads[0], -1: payloads[-1]}.values():
            error = jsonschema.exceptions.best_match(
                jsonschema.Draft202012Validator(schema).iter_errors(loads(data))
            )
            if error is not None:
                raise RecordingError(
                    f"{topic} message does not match {schema['title']}: {error.message} "
                    f"(at {'/'.join(map(str, error.absolute_path)) or 'top level'})"
                )


def check_same(decoded: dict[str, np.ndarray], cached: dict[str, np.ndarray]) -> None:
    """The arrays attachment must hold exactly what the topics say."""
    if set(decoded) != set(cached):
        diff = sorted(set(decoded) ^ set(cached))
        raise RecordingError(f"arrays attachment and topics disagree on keys {diff}")
    for key, value in decoded.items():
        if value.dtype != cached[key].dtype or not np.array_equal(value, cached[key]):
            raise RecordingError(f"arrays attachment disagrees with the topics on {key!r}")


def expected_shape(
    key: str, fingers: Sequence[str], joint_names: Sequence[str], counts: Mapping[str, int]
) -> tuple[tuple[int, ...], np.dtype]:
    """(shape, dtype) that array `key` of `RecordingReader.arrays()` must have, given the
    message counts per topic; RecordingError for a key the contract does not define."""
    n_frames, n, j = counts[tp.FINGERTIPS], len(fingers), len(joint_names)
    shapes = {
        "t": (n_frames,),
        "contact": (n_frames, n),
        **dict.fromkeys(("x_o", "f", "moment"), (n_frames, n, 3)),
        **dict.fromkeys(("q", "qd", "tau"), (n_frames, j)),
    }
    for key_, topic in (("targets", tp.TARGETS), ("operator", tp.OPERATOR)):
        if counts.get(topic, 0):
            shapes[key_] = (n_frames, n, 3)
    if counts.get(tp.CAMERA, 0):
        shapes["image_t"] = (counts[tp.CAMERA],)
    for prefix, topic in (("objects/", tp.OBJECTS), ("links/", tp.TF)):
        if key.startswith(prefix) and key.endswith(("/pos", "/quat")) and counts.get(topic, 0):
            shapes[key] = (n_frames, 3 if key.endswith("/pos") else 4)
    if key not in shapes:
        raise RecordingError(
            f"unexpected array {key!r}; the topics of this recording define {sorted(shapes)}"
        )
    return shapes[key], np.dtype(bool if key == "contact" else np.float64)


def check_arrays(
    arrays: Mapping[str, np.ndarray],
    fingers: Sequence[str],
    joint_names: Sequence[str],
    counts: Mapping[str, int],
) -> None:
    """Shapes, dtypes and presence of `RecordingReader.arrays()` keys; RecordingError if off."""
    for key, arr in arrays.items():
        shape, dtype = expected_shape(key, fingers, joint_names, counts)
        if arr.shape != shape or arr.dtype != dtype:
            raise RecordingError(
                f"array {key!r} must be {dtype} {shape}, got {arr.dtype} {arr.shape}"
            )
    wanted = [*_REQUIRED_KEYS, *(["targets"] if counts.get(tp.TARGETS, 0) else [])]
    wanted += ["operator"] if counts.get(tp.OPERATOR, 0) else []
    wanted += ["image_t"] if counts.get(tp.CAMERA, 0) else []
    missing = [k for k in wanted if k not in arrays]
    if counts.get(tp.OBJECTS, 0) and not any(k.startswith("objects/") for k in arrays):
        missing.append("objects/...")
    for key in arrays:
        if key.endswith("/pos") and key[: -len("/pos")] + "/quat" not in arrays:
            missing.append(key[: -len("/pos")] + "/quat")
    if missing:
        raise RecordingError(f"arrays lack {', '.join(missing)}")
    if not (np.diff(arrays["t"]) > 0).all():
        raise RecordingError("frame times must increase strictly")
