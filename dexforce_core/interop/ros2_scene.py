"""Where an imported demo lives: a sim task's scene, or the hand alone.

With a task (`--task`): the task's scene, so the demo can be replayed in simulation, its
fingers, and its initial configuration from the map's `object`: `init` as given, or
the task's `Task.init_from_pose` of the object's pose (its /tf frame at t0, or a fixed
pose in the palm frame), checked by resetting the scene to it. Without a task: the hand
alone (no table) in `<data_dir>/ros2/`; such a recording has no initial configuration,
so it cannot be replayed in simulation (`pipeline.files.check_replayable` says so).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from dexforce_core.constants import FRAME_HZ
from dexforce_core.errors import ConfigError
from dexforce_core.hand import HandCfg, build_hand_spec, scene_assets
from dexforce_core.interop.hand_fk import HandFK
from dexforce_core.interop.ros2_map import ObjectMap, Ros2Map
from dexforce_core.interop.ros2_plan import OBJECT_WINDOW_NS, Plan, Start
from dexforce_core.recording import RecordingMeta
from dexforce_core.tasks import TaskEnv
from dexforce_core.transforms import mat_from_quat, quat_from_mat

REAL_TASK = "ros2"
"""The folder (and metadata task) of demos imported without a sim task."""
SOURCE = "ros2"
"""`meta.extra["source"]` of an imported recording."""
DEFAULT_IMAGE_SIZE = 128


@dataclass
class Scene:
    """The model the import runs forward kinematics on and stores as the scene MJCF."""

    task: str
    fingers: tuple[str, ...] | None
    model: mujoco.MjModel
    scene_xml: str
    env: TaskEnv | None
    variant: str

    @property
    def scene_assets(self) -> dict[str, bytes]:
        """The mesh files the scene MJCF names, stored with it so the recording compiles
        on its own."""
        return self.env.scene_assets if self.env is not None else scene_assets(self.scene_xml)

    @classmethod
    def build(cls, task: str | None, variant: str = "default") -> Scene:
        """The task's scene (NotFoundError/ConfigError for unknown ones), or the hand."""
        if task is None:
            spec = build_hand_spec(HandCfg(table=False))
            return cls(REAL_TASK, None, spec.compile(), spec.to_xml(), None, "default")
        env = TaskEnv(task, variant)
        return cls(task, env.info.fingers, env.model, env.scene_xml, env, variant)

    def object_frame(self, rmap: Ros2Map) -> str | None:
        """The /tf frame the object's initial pose comes from, if any."""
        return rmap.object.tf_frame if self.env is not None and rmap.object else None

    def image_size(self, rmap: Ros2Map) -> int | None:
        """Square size of the stored wrist images (None: as recorded)."""
        if rmap.image is None or rmap.image.size == "keep":
            return None
        if rmap.image.size is not None:
            return rmap.image.size
        return self.env.info.image_size if self.env is not None else DEFAULT_IMAGE_SIZE

    def init(self, rmap: Ros2Map, start: Start, fk: HandFK) -> dict | None:
        """The task's initial configuration (None without a task); ConfigError if the map
        does not give one or it is not what the task's reset takes."""
        if self.env is None:
            return None
        task = self.env.task
        obj = rmap.object
        if obj is None:
            raise ConfigError(
                f"a demo of {self.task} needs the object's initial pose: give the map an "
                "object with tf_frame (a /tf frame), pos (+ quat_wxyz, palm frame) or init "
                f"(keys {', '.join(task.init_keys(self.variant))})"
            )
        if obj.init is not None:
            init = dict(obj.init)
        else:
            R_o, p_o = self._object_pose(obj, rmap.palm_frame, start)
            R_palm, p_palm = fk.palm()
            init = task.init_from_pose(
                p_palm + R_palm @ p_o, quat_from_mat(R_palm @ R_o), self.variant
            )
        self._check(self.env, init)
        return init

    @staticmethod
    def _object_pose(obj: ObjectMap, palm: str, start: Start) -> tuple[np.ndarray, np.ndarray]:
        """The object's orientation (3, 3) and position (3,) m in the palm frame."""
        if obj.pos is not None:
            return mat_from_quat(np.array(obj.quat_wxyz)), np.array(obj.pos)
        found = start.tf.lookup(palm, str(obj.tf_frame), start.t0_ns, OBJECT_WINDOW_NS)
        if found is None:
            raise ConfigError(
                f"the object frame {obj.tf_frame!r} is not connected to {palm!r} "
                f"in /tf within {OBJECT_WINDOW_NS / 1e9:g} s of the start"
            )
        return found

    def _check(self, env: TaskEnv, init: dict) -> None:
        keys = env.task.init_keys(self.variant)
        if set(init) != set(keys):
            raise ConfigError(
                f"object.init for {self.task} must have the keys {', '.join(keys)}; "
                f"got {', '.join(init) or 'none'}"
            )
        try:
            env.reset(init=init)
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise ConfigError(f"{self.task} cannot start from object.init {init}: {exc}") from None

    def meta(
        self,
        plan: Plan,
        init: dict | None,
        source_id: str | None,
        file: dict[str, Any],
    ) -> RecordingMeta:
        """The recording's metadata: source "ros2", the map and the input file (name,
        SHA-256) under extra["ros2"], and the task's init and variant."""
        extra: dict[str, Any] = {"source": SOURCE, "ros2": {"map": plan.rmap.to_json(), **file}}
        if self.env is not None:
            extra |= {"init": init, "variant": self.variant}
        return RecordingMeta(
            task=self.task,
            seed=0,
            stage=plan.stage,
            fingers=plan.names,
            rate_hz=FRAME_HZ,
            timestep=float(self.model.opt.timestep),
            source_id=source_id,
            extra=extra,
        )
