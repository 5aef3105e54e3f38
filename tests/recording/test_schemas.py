"""Messages validate against Foxglove's JSON Schemas (../shared/foxglove-schemas) and ours."""

from __future__ import annotations

import json

import jsonschema
import numpy as np
import pytest
from rec_helpers import demo_recording, foxglove_schema_dir, make_frames, write

from dexforce_core.recording import Annotation, RecordingReader, annotate
from dexforce_core.recording import topics as tp

FOXGLOVE = foxglove_schema_dir()
needs_foxglove = pytest.mark.skipif(FOXGLOVE is None, reason="../shared/foxglove-schemas not found")


def _foxglove_schema(schema_name: str) -> dict:
    return json.loads((FOXGLOVE / f"{schema_name.removeprefix('foxglove.')}.json").read_text())


def _messages(path) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    with RecordingReader(path) as rec:
        for topic, _, data in rec.messages():
            out.setdefault(topic, []).append(json.loads(data))
    return out


def _annotated_recording(tmp_path):
    """The demo recording with every kind of /events message."""
    recording = demo_recording(tmp_path)
    annotate(
        recording,
        success="success",
        notes="ok",
        trim=(0.1, 1.5),
        events=[Annotation(0.2, 0.4, "lift")],
    )
    return recording


@needs_foxglove
def test_foxglove_topics_validate_against_foxglove_schemas(tmp_path):
    messages = _messages(_annotated_recording(tmp_path))
    foxglove_topics = [s for s in tp.TOPICS.values() if s.schema_name.startswith("foxglove.")]
    assert {s.topic for s in foxglove_topics} <= set(messages)
    for spec in foxglove_topics:
        validator = jsonschema.Draft202012Validator(_foxglove_schema(spec.schema_name))
        for msg in messages[spec.topic]:
            validator.validate(msg)


def test_every_topic_validates_against_our_schema(tmp_path):
    messages = _messages(_annotated_recording(tmp_path))
    for topic, msgs in messages.items():
        schema = tp.schema_dict(tp.TOPICS[topic].schema_name)
        jsonschema.Draft202012Validator.check_schema(schema)
        validator = jsonschema.Draft202012Validator(schema)
        for msg in msgs:
            validator.validate(msg)


@needs_foxglove
def test_our_foxglove_schemas_match_foxglove_titles_and_required_fields():
    """Drift check: the schema we embed under a Foxglove name is that schema's subset."""
    for spec in tp.TOPICS.values():
        if not spec.schema_name.startswith("foxglove."):
            continue
        ours, theirs = tp.schema_dict(spec.schema_name), _foxglove_schema(spec.schema_name)
        assert ours["title"] == theirs["title"] == spec.schema_name
        assert set(ours["required"]) == set(theirs["required"])
        assert set(ours["properties"]) == set(theirs["properties"])


def _rotate(q_xyzw: dict, v: np.ndarray) -> np.ndarray:
    x, y, z, w = (q_xyzw[k] for k in "xyzw")
    u = np.array([x, y, z])
    return v + 2 * w * np.cross(u, v) + 2 * np.cross(u, np.cross(u, v))


def test_quaternions_are_xyzw_in_foxglove_messages_and_arrows_point_along_force(tmp_path):
    recording = demo_recording(tmp_path)
    messages = _messages(recording)
    with RecordingReader(recording) as rec:
        a = rec.arrays()
    [palm] = [t for t in messages[tp.TF][7]["transforms"] if t["child_frame_id"] == "palm"]
    w, x, y, z = a["links/palm/quat"][7]
    assert palm["rotation"] == {"x": x, "y": y, "z": z, "w": w}
    [cube] = [t for t in messages[tp.TF][7]["transforms"] if t["child_frame_id"] == "object/cube"]
    assert cube["translation"] == dict(zip("xyz", a["objects/cube/pos"][7].tolist(), strict=True))
    [forces] = [e for e in messages[tp.SCENE][7]["entities"] if e["id"] == "forces"]
    for arrow, f in zip(forces["arrows"], a["f"][7], strict=True):
        direction = _rotate(arrow["pose"]["orientation"], np.array([1.0, 0.0, 0.0]))
        np.testing.assert_allclose(direction, f / np.linalg.norm(f), atol=1e-12)
        length = arrow["shaft_length"] + arrow["head_length"]
        assert length == pytest.approx(0.02 * np.linalg.norm(f))
    [spheres] = [e for e in messages[tp.SCENE][7]["entities"] if e["id"] == "fingertips"]
    assert [s["pose"]["position"]["x"] for s in spheres["spheres"]] == a["x_o"][7, :, 0].tolist()


_FIELD_TYPES = ("boolean", "string", "number", "integer", "object", "array")


def _foxglove_can_parse(schema: dict, where: str = "root") -> None:
    """The structural rules of Foxglove's `parseJsonSchema` (foxglove/studio, mcap-support),
    which turns a JSON Schema into the datatypes its panels use: every object has
    "properties"; every field has a supported "type" (or a oneOf of numeric consts);
    array items have a supported type (no nested arrays); only base64 contentEncoding."""
    assert schema.get("type") == "object", f"{where}: not an object schema"
    for name, field in schema["properties"].items():
        path = f"{where}.{name}"
        if isinstance(field.get("oneOf"), list):
            assert all(isinstance(alt.get("const"), int) for alt in field["oneOf"]), path
            continue
        assert field.get("type") in _FIELD_TYPES, f"{path}: unsupported type"
        if field["type"] == "string":
            assert field.get("contentEncoding") in (None, "base64"), path
        elif field["type"] == "object":
            _foxglove_can_parse(field, path)
        elif field["type"] == "array":
            item = field.get("items", {})
            assert item.get("type") in _FIELD_TYPES[:-1], f"{path}: unsupported array items"
            if item["type"] == "string":
                assert "contentEncoding" not in item, path
            elif item["type"] == "object":
                _foxglove_can_parse(item, path)


def test_foxglove_can_parse_every_schema_we_write():
    for spec in tp.TOPICS.values():
        _foxglove_can_parse(tp.schema_dict(spec.schema_name), spec.schema_name)


@needs_foxglove
def test_foxglove_parser_rules_accept_foxglove_own_schemas():
    """Checks the rules above against the schemas Foxglove itself ships."""
    for spec in tp.TOPICS.values():
        if spec.schema_name.startswith("foxglove."):
            _foxglove_can_parse(_foxglove_schema(spec.schema_name), spec.schema_name)


def test_arrow_orientation_edge_cases(tmp_path):
    """f along -x needs a half turn (the generic formula divides by zero); f = 0: no arrow."""
    [frame] = make_frames(1)
    frame.f = np.array([[-2.0, 0.0, 0.0], [0.0, 0.0, 3.0], [0.0, 0.0, 0.0], [1e-3, -1e-3, 0.0]])
    path = write(tmp_path / "a.mcap", [frame])
    [scene] = _messages(path)[tp.SCENE]
    [forces] = [e for e in scene["entities"] if e["id"] == "forces"]
    assert len(forces["arrows"]) == 3
    for arrow, f in zip(forces["arrows"], frame.f[[0, 1, 3]], strict=True):
        direction = _rotate(arrow["pose"]["orientation"], np.array([1.0, 0.0, 0.0]))
        np.testing.assert_allclose(direction, f / np.linalg.norm(f), atol=1e-12)
