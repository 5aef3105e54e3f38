"""The closed sets of names the studio accepts, each defined once.

Every set is a `Literal` type (for type checkers, pydantic request models and /docs)
and a tuple derived from it with `typing.get_args` (for argparse `choices`, validation
messages and UI dropdowns), so adding a name in one place adds it everywhere. This
module imports nothing heavy: the recording reader, the server's request models and
the CLI parser all use it without loading MuJoCo or torch.
"""

from __future__ import annotations

from typing import Literal, get_args

Finger = Literal["ff", "mf", "rf", "th"]
FINGERS: tuple[Finger, ...] = get_args(Finger)
"""The Allegro hand's fingers, in the order of its joints: index, middle, ring, thumb."""

Stage = Literal["kinesthetic", "replay", "rollout"]
STAGES: tuple[Stage, ...] = get_args(Stage)
"""Where a recording comes from: Stage-1 demo, Stage-2 replay, policy rollout."""

OutcomeLabel = Literal["success", "partial", "failure"]
OUTCOMES: tuple[OutcomeLabel, ...] = get_args(OutcomeLabel)
"""How an episode ended, as the task judges it (or a person labels it)."""

TargetKind = Literal["force_informed", "observed"]
TARGET_KINDS: tuple[TargetKind, ...] = get_args(TargetKind)
"""What a replay tracks: force-informed targets x_f = x_o + k_f f, or x_o itself."""

Action = TargetKind
ACTIONS: tuple[Action, ...] = TARGET_KINDS
"""What a policy predicts: the targets a replay would track (x_f, or the next x_o)."""

Observation = Literal["rgb_ft", "rgb_contact", "rgb", "state_ft", "state_contact", "state"]
OBSERVATIONS: tuple[Observation, ...] = get_args(Observation)
"""Policy observation variants: wrist image or state, with F/T, binary contact or neither."""

ImportStage = Literal["kinesthetic", "replay"]
IMPORT_STAGES: tuple[ImportStage, ...] = get_args(ImportStage)
"""What a real-robot ROS 2 bag comes in as: a Stage-1 demo or a real Stage-2 replay."""

Ros2Preset = Literal["wonik_ros2", "simlab_v4"]
ROS2_PRESETS: tuple[Ros2Preset, ...] = get_args(Ros2Preset)
"""The Allegro drivers whose names a ROS 2 import knows (`interop.ros2_map.PRESETS`)."""

ForceConvention = Literal["environment_on_tip", "tip_on_environment"]
FORCE_CONVENTIONS: tuple[ForceConvention, ...] = get_args(ForceConvention)
"""Which force an F/T sensor's reading is: the environment's on the tip, or the tip's on
the environment (what the studio stores)."""

ModelSize = Literal["tiny", "small", "paper"]
MODEL_SIZES: tuple[ModelSize, ...] = get_args(ModelSize)
"""Diffusion Policy U-Net widths: tiny (tests), small (CPU), paper (256/512/1024)."""

ExportFormat = Literal["lerobot", "zarr"]
EXPORT_FORMATS: tuple[ExportFormat, ...] = get_args(ExportFormat)
"""Dataset formats of other tools: LeRobot v3.0, Diffusion Policy's ReplayBuffer zarr."""

VideoCodec = Literal["av1", "h264"]
VIDEO_CODECS: tuple[VideoCodec, ...] = get_args(VideoCodec)
"""Codecs of an exported LeRobot video: AV1 (LeRobot's default), h264 (the fallback)."""
