"""`Ros2Map`: how a ROS 2 bag of a real Allegro hand maps onto the studio's hand.

A map (JSON) names:
- `joint_states`: the `sensor_msgs/msg/JointState` topic, and `joints`: bag joint name ->
  studio joint name (`ffj0` .. `thj3`, Menagerie's), matched by name, never by order;
  every one of the 16 studio joints must be mapped; other joints in the bag are ignored;
- `fingers`: per studio finger (`ff`, `mf`, `rf`, `th`) its fingertip F/T sensor's
  `geometry_msgs/msg/WrenchStamped` topic (`wrench`), the sensor's `mount` (position, m,
  and orientation, `quat_wxyz` or URDF-style `rpy`, rad, of the sensor frame in the
  finger's distal link frame; default: the studio's sensor site at the fingertip base,
  axes along the distal link's) and its `convention`: whether the reading is the force
  the environment exerts on the tip (`environment_on_tip`, the usual F/T convention)
  or the force the tip exerts on the environment (`tip_on_environment`). Optionally
  `tf_frame` + `tf_point` (that /tf frame's origin in the distal link frame, m) for the
  kinematics cross-check, and `target` (a `geometry_msgs/msg/PointStamped` topic of
  commanded targets, for Stage-2 bags);
- `palm_frame`: the hand's base frame in /tf and of the targets (the URDF's palm link,
  whose frame is the studio palm body's);
- `tare_s`: [t0, t1] s after the start over which each sensor is tared (default the
  first 0.5 s; the hand must be free of contact then);
- optional `image` (`sensor_msgs/msg/CompressedImage` wrist camera; `size`: square
  pixels the images are cropped and scaled to, null to keep them), `object` (for
  `--task`: the object's initial pose from a /tf frame, a fixed pose in the palm frame,
  or the task's initial configuration itself), `tf_topics`, `max_gap_s`.

Presets (`PRESETS`) hold what the drivers fix, checked against their URDFs (see
tests/interop/test_ros2_presets.py): `wonik_ros2` (Wonikrobotics-git/allegro_hand_ros2,
joints `ah_joint00..33`, finger 0 the thumb, then index, middle, ring) and `simlab_v4`
(simlabrobotics/allegro_hand_ros_v4, the ROS 1 driver, joints `joint_0.0..15.0`: index
0-3, middle 4-7, ring 8-11, thumb 12-15). Neither driver publishes F/T sensors, so a
preset's wrench topics (`/ft/<finger>/wrench`, environment-on-tip, at the studio's
sensor site) are a convention of ours and optional: fingers whose topic the bag lacks
are skipped. A map file may start from a preset (`"preset": ...`) and override any part;
the fingers it names are required.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from dexforce_core.errors import ConfigError
from dexforce_core.kinds import FINGERS, Finger, ForceConvention, Ros2Preset

STUDIO_JOINTS: tuple[str, ...] = tuple(f"{f}j{i}" for f in FINGERS for i in range(4))
"""The studio's (Menagerie's) joint names, the order of a recording's q."""

MAX_TARE_S = 60.0
MAX_TARE_LEN_S = 10.0
IMAGE_SIZES = (16, 1024)

Topic = Annotated[str, Field(pattern=r"^/[A-Za-z0-9_/]+$", max_length=256)]
FrameId = Annotated[str, Field(pattern=r"^[^\s]+$", max_length=256)]
Num = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = tuple[Num, Num, Num]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Mount(_Model):
    """A frame fixed to a finger's distal link: position (m) and orientation (wxyz)."""

    pos: Vec3 = (0.0, 0.0, 0.0)
    quat_wxyz: tuple[Num, Num, Num, Num] = (1.0, 0.0, 0.0, 0.0)

    @model_validator(mode="before")
    @classmethod
    def _rpy(cls, data: Any) -> Any:
        if not (isinstance(data, dict) and "rpy" in data):
            return data
        if "quat_wxyz" in data:
            raise ValueError("give the orientation as quat_wxyz or rpy, not both")
        rpy = data["rpy"]
        ok = isinstance(rpy, list | tuple) and len(rpy) == 3
        if not ok or not all(isinstance(a, int | float) and math.isfinite(a) for a in rpy):
            raise ValueError(f"rpy must be 3 finite numbers (rad), got {rpy!r}")
        rest = {k: v for k, v in data.items() if k != "rpy"}
        return rest | {"quat_wxyz": list(quat_from_rpy((rpy[0], rpy[1], rpy[2])))}

    @model_validator(mode="after")
    def _check(self) -> Mount:
        if math.dist(self.pos, (0.0, 0.0, 0.0)) > 0.2:
            raise ValueError(f"pos {self.pos} is more than 0.2 m from the distal link")
        norm = math.sqrt(sum(c * c for c in self.quat_wxyz))
        if not 0.9 < norm < 1.1:
            raise ValueError(f"quat_wxyz {self.quat_wxyz} must be a unit quaternion")
        object.__setattr__(self, "quat_wxyz", tuple(c / norm for c in self.quat_wxyz))
        return self


class FingerMap(_Model):
    """One finger's fingertip sensor (and optional /tf frame and target topic)."""

    wrench: Topic
    convention: ForceConvention
    mount: Mount | None = None
    tf_frame: FrameId | None = None
    tf_point: Vec3 = (0.0, 0.0, 0.0)
    target: Topic | None = None
    optional: bool = False


class ImageMap(_Model):
    """The wrist camera; `size`: square pixels to crop and scale to (default: the task's
    image size, 128 without a task), or "keep"."""

    topic: Topic
    size: Annotated[int, Field(ge=IMAGE_SIZES[0], le=IMAGE_SIZES[1])] | Literal["keep"] | None = (
        None
    )


class ObjectMap(_Model):
    """Where the task's object starts: exactly one of `tf_frame`, `pos` (+ `quat_wxyz`,
    palm frame) or `init` (the task's initial configuration itself)."""

    name: str | None = None
    tf_frame: FrameId | None = None
    pos: Vec3 | None = None
    quat_wxyz: tuple[Num, Num, Num, Num] = (1.0, 0.0, 0.0, 0.0)
    init: dict[str, Any] | None = None

    @model_validator(mode="after")
    def _one_source(self) -> ObjectMap:
        given = [k for k in ("tf_frame", "pos", "init") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                f"give exactly one of tf_frame, pos or init for the object, got {given or 'none'}"
            )
        return self


class Ros2Map(_Model):
    """A validated map (see the module docstring); build it with `load_map`."""

    preset: Ros2Preset | None = None
    joint_states: Topic = "/joint_states"
    joints: dict[Annotated[str, Field(min_length=1, max_length=256)], str]
    palm_frame: FrameId = "palm_link"
    fingers: dict[Finger, FingerMap]
    tare_s: tuple[Num, Num] = (0.0, 0.5)
    tf_topics: tuple[Topic, ...] = ("/tf", "/tf_static")
    image: ImageMap | None = None
    object: ObjectMap | None = None
    max_gap_s: Annotated[float, Field(gt=0.0, le=10.0)] = 0.25

    @model_validator(mode="after")
    def _check(self) -> Ros2Map:
        bad = sorted({v for v in self.joints.values() if v not in STUDIO_JOINTS})
        if bad:
            raise ValueError(
                f"joints map onto unknown studio joints {bad}; allowed: {', '.join(STUDIO_JOINTS)}"
            )
        targets = list(self.joints.values())
        twice = sorted({v for v in targets if targets.count(v) > 1})
        if twice:
            raise ValueError(f"studio joints {twice} are mapped from more than one bag joint")
        missing = [j for j in STUDIO_JOINTS if j not in targets]
        if missing:
            raise ValueError(f"joints must map onto all 16 studio joints; missing {missing}")
        if not self.fingers:
            raise ValueError(f"fingers must name at least one of {', '.join(FINGERS)}")
        t0, t1 = self.tare_s
        if not 0.0 <= t0 < t1 <= MAX_TARE_S:
            raise ValueError(
                f"tare_s {list(self.tare_s)} must be [t0, t1] with 0 <= t0 < t1 <= 600"
            )
        return self

    def to_json(self) -> dict[str, Any]:
        """The map as plain JSON (what a recording's metadata stores)."""
        return self.model_dump(mode="json", exclude_none=True)

    def finger_maps(self) -> dict[str, FingerMap]:
        """Finger name -> its map, in the map's order."""
        return {str(f): m for f, m in self.fingers.items()}

    def joint_of(self) -> dict[str, str]:
        """Studio joint name -> bag joint name."""
        return {studio: bag for bag, studio in self.joints.items()}


def load_map(data: dict | Path | None = None, preset: str | None = None) -> Ros2Map:
    """A validated map from `data` (a dict, or the path of a JSON file) and/or a preset.

    `data` may name a preset itself (`"preset"`); `preset` and `data["preset"]` must
    agree. Raises ConfigError naming every invalid field (as `fingers.ff.wrench: ...`).
    """
    if data is None:
        override: dict = {}
    elif isinstance(data, dict):
        override = data
    else:
        try:
            override = map_from_json(Path(data).read_text())
        except OSError as exc:
            raise ConfigError(f"cannot read the map file {data}: {exc}") from None
    name = override.get("preset", preset)
    if preset is not None and name != preset:
        raise ConfigError(f"the map names preset {name!r} but {preset!r} was asked for")
    if name is None:
        if not override:
            raise ConfigError(f"give a map or a preset; presets: {', '.join(PRESETS)}")
        merged = override
    else:
        if name not in PRESETS:
            raise ConfigError(f"unknown preset {name!r}; allowed: {', '.join(PRESETS)}")
        merged = _merge(PRESETS[name](), override)
    try:
        return Ros2Map.model_validate(merged)
    except ValidationError as exc:
        raise ConfigError(f"invalid ROS 2 map: {_errors(exc)}") from None


def map_from_json(text: str | bytes) -> dict:
    """A map sent as JSON text, as a dict (ConfigError if it is not a JSON object)."""
    try:
        out = json.loads(text)
    except ValueError as exc:
        raise ConfigError(f"the map is not valid JSON: {exc}") from None
    if not isinstance(out, dict):
        raise ConfigError(f"the map must be a JSON object, got {type(out).__name__}")
    return out


def _merge(base: dict, override: dict) -> dict:
    """`override` on top of a preset: `joints` replaces the preset's as a whole; each
    finger merges key by key and becomes required unless it says `optional`."""
    out = dict(base)
    for key, value in override.items():
        if key == "fingers" and isinstance(value, dict):
            fingers = dict(base.get("fingers", {}))
            for f, fmap in value.items():
                if isinstance(fmap, dict):
                    fingers[f] = {**fingers.get(f, {}), "optional": False, **fmap}
                else:
                    fingers[f] = fmap
            out["fingers"] = fingers
        else:
            out[key] = value
    return out


def _errors(exc: ValidationError) -> str:
    return "; ".join(f"{'.'.join(map(str, e['loc'])) or 'map'}: {e['msg']}" for e in exc.errors())


def quat_from_rpy(rpy: tuple[float, float, float]) -> tuple[float, float, float, float]:
    """wxyz quaternion of URDF roll-pitch-yaw (rad): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (0.5 * a for a in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


# -- presets --------------------------------------------------------------------------

TARGET_TOPIC = "/dexforce/targets/{finger}"
"""Where `dexforce targets` writes each finger's x_f, and where a preset looks for the
commanded targets of a Stage-2 bag."""
WRENCH_TOPIC = "/ft/{finger}/wrench"
FINGER_TIP_BASE_M = 0.0267
"""m along the distal link's z from its origin to the fingertip link of both URDFs
(`link_x4` / `link_N.0_tip`), except simlab's thumb (0.0423)."""


def _fingers(tip_frames: dict[str, tuple[str, float]]) -> dict[str, dict]:
    return {
        f: {
            "wrench": WRENCH_TOPIC.format(finger=f),
            "convention": "environment_on_tip",
            "tf_frame": frame,
            "tf_point": [0.0, 0.0, z],
            "target": TARGET_TOPIC.format(finger=f),
            "optional": True,
        }
        for f, (frame, z) in tip_frames.items()
    }


def _wonik_ros2() -> dict:
    # allegro_hand_v4_description (prefix "ah_"): finger k = thumb, index, middle, ring.
    order = ("th", "ff", "mf", "rf")
    return {
        "preset": "wonik_ros2",
        "joint_states": "/joint_states",
        "joints": {f"ah_joint{k}{i}": f"{f}j{i}" for k, f in enumerate(order) for i in range(4)},
        "palm_frame": "ah_palm_link",
        "fingers": _fingers({f: (f"ah_link_{k}4", FINGER_TIP_BASE_M) for k, f in enumerate(order)}),
    }


def _simlab_v4() -> dict:
    # allegro_hand_description (ROS 1): joint_N.0, N = 4 k + i for fingers in FINGERS order.
    return {
        "preset": "simlab_v4",
        "joint_states": "/allegroHand_0/joint_states",
        "joints": {
            f"joint_{4 * k + i}.0": f"{f}j{i}" for k, f in enumerate(FINGERS) for i in range(4)
        },
        "palm_frame": "palm_link",
        "fingers": _fingers(
            {
                f: (f"link_{4 * k + 3}.0_tip", 0.0423 if f == "th" else FINGER_TIP_BASE_M)
                for k, f in enumerate(FINGERS)
            }
        ),
    }


PRESETS = {"wonik_ros2": _wonik_ros2, "simlab_v4": _simlab_v4}
"""Preset name (`kinds.ROS2_PRESETS`) -> a function returning its map as JSON (a fresh
dict each call)."""
