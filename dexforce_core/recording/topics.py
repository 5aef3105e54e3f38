"""The recording contract: topic names, their schema names, and which chunk group holds them.

Schemas are JSON Schemas in the package-data folder `schemas/` (schema encoding
`jsonschema`, message encoding `json`). Foxglove topics use Foxglove's well-known
schema names, with a schema of ours that accepts a subset of what Foxglove's accepts,
so Foxglove and Lichtblick draw a recording with no extension. Foxglove turns each
schema into datatypes and rejects what it cannot map: every object schema lists its
"properties" (so per-name maps with free keys are arrays of {"name": ...} instead) and
every array has typed, non-array items (tests/recording/test_schemas.py checks this).

Chunk groups: the writer closes separate chunks for the state topics, the 3D-view topics,
the scene's models, images and events, so that reading one kind of data decompresses
only its chunks.

/scene/models is one message at the first frame: the hand's meshes and the objects'
shapes, frame-locked to the /tf frames of their bodies (see `scene_models`). It is a
topic of its own because a player that seeks shows the latest message of each topic:
on /scene, the per-frame markers would replace the models.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from importlib import resources

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"

FINGERTIPS = "/hand/fingertips"
JOINTS = "/hand/joints"
TARGETS = "/hand/targets"
OPERATOR = "/operator"
OBJECTS = "/objects"
TF = "/tf"
SCENE = "/scene"
SCENE_MODELS = "/scene/models"
CAMERA = "/camera/wrist"
EVENTS = "/events"

SCENE_ATTACHMENT = "scene.xml"
WORLD_FRAME = "world"
OBJECT_FRAME_PREFIX = "object/"
CAMERA_FRAME = "wrist_camera"


@dataclass(frozen=True)
class TopicSpec:
    """One topic of the contract: its schema name and chunk group."""

    topic: str
    schema_name: str
    group: str


TOPICS: dict[str, TopicSpec] = {
    s.topic: s
    for s in (
        TopicSpec(FINGERTIPS, "dexforce.Fingertips", "state"),
        TopicSpec(JOINTS, "foxglove.JointStates", "state"),
        TopicSpec(TARGETS, "dexforce.FingertipTargets", "state"),
        TopicSpec(OPERATOR, "dexforce.OperatorPoints", "state"),
        TopicSpec(OBJECTS, "dexforce.ObjectPoses", "state"),
        TopicSpec(TF, "foxglove.FrameTransforms", "view"),
        TopicSpec(SCENE, "foxglove.SceneUpdate", "view"),
        TopicSpec(SCENE_MODELS, "foxglove.SceneUpdate", "models"),
        TopicSpec(CAMERA, "foxglove.CompressedImage", "image"),
        TopicSpec(EVENTS, "foxglove.Event", "events"),
    )
}

REQUIRED_TOPICS = (FINGERTIPS, JOINTS)
"""Topics every recording has; the others are present when their data exists."""

STATE_TOPICS = (FINGERTIPS, JOINTS, TARGETS, OPERATOR, OBJECTS)
"""Topics written once per frame whose numbers `RecordingReader.arrays` returns (with /tf)."""


@cache
def schema_text(schema_name: str) -> bytes:
    """The JSON Schema of `schema_name` as compact UTF-8 JSON (what is stored in the MCAP)."""
    raw = resources.files(__package__).joinpath("schemas", f"{schema_name}.json").read_text()
    return json.dumps(json.loads(raw), separators=(",", ":")).encode()


@cache
def schema_dict(schema_name: str) -> dict:
    """The JSON Schema of `schema_name` as a dict (for jsonschema validation)."""
    return json.loads(schema_text(schema_name))
