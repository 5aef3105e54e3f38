"""`SceneModel`: the MuJoCo model the page draws, and how a recorded frame poses it.

A recording stores joint angles `q` (by joint name) and object poses; posing means
writing them into this model's own `MjData` and running forward kinematics (no
physics). The model of a recording comes from its task (`TaskEnv`, cached per task and
variant) with the recording's initial configuration applied, so fixtures such as a
goal marker sit where they were; a task this installation does not know falls back to
the scene MJCF stored in the recording (`model_from_scene_xml`). Each `SceneModel` owns
a private copy of the model: `ViserMujocoScene` edits `model.vis`, and the live
session's model is shared.
"""

from __future__ import annotations

import copy
import functools
import logging
import threading
from collections.abc import Mapping, Sequence

import mujoco
import numpy as np

from dexforce_core.errors import DexForceError
from dexforce_core.hand import model_from_scene_xml
from dexforce_core.recording import RecordingMeta
from dexforce_core.tasks import TaskEnv, task_names

log = logging.getLogger(__name__)
_ENV_LOCK = threading.Lock()  # the cached envs' models are edited by task.reset, then copied


class SceneModel:
    """A private model copy plus index maps from recorded names to `qpos`.

    Args:
        model: compiled model (copied).
        key: identifies what the model shows; equal keys may share a drawn scene.
    """

    def __init__(self, model: mujoco.MjModel, key: tuple) -> None:
        self.model = copy.deepcopy(model)
        self.data = mujoco.MjData(self.model)
        self.key = key
        mujoco.mj_kinematics(self.model, self.data)
        self._joints: tuple[np.ndarray, np.ndarray] | None = None
        self._objects: dict[str, int] = {}

    def bind(self, joint_names: Sequence[str], object_names: Sequence[str]) -> SceneModel:
        """Map a recording's joint and object names onto this model; unknown ones are skipped."""
        cols, adrs = [], []
        for col, name in enumerate(joint_names):
            jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid >= 0:
                cols.append(col)
                adrs.append(self.model.jnt_qposadr[jid])
        self._joints = (np.array(cols, dtype=int), np.array(adrs, dtype=int))
        self._objects = {}
        for name in object_names:
            adr = _free_joint_qposadr(self.model, name)
            if adr is not None:
                self._objects[name] = adr
        return self

    def pose(
        self, q: np.ndarray, objects: Mapping[str, tuple[np.ndarray, np.ndarray]]
    ) -> mujoco.MjData:
        """Pose the model from joint angles (recording order, rad) and object poses
        (name -> (pos (3,) m, quat wxyz (4,))); returns the posed data."""
        if self._joints is not None:
            cols, adrs = self._joints
            self.data.qpos[adrs] = q[cols]
        for name, adr in self._objects.items():
            pose = objects.get(name)
            if pose is not None:
                self.data.qpos[adr : adr + 3] = pose[0]
                self.data.qpos[adr + 3 : adr + 7] = pose[1]
        mujoco.mj_kinematics(self.model, self.data)
        return self.data

    def pose_qpos(self, qpos: np.ndarray) -> mujoco.MjData:
        """Pose the model from a full `qpos` of the same model (the live session's)."""
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        return self.data


def scene_key(meta: RecordingMeta) -> tuple:
    """What a task scene shows: task, variant and initial configuration. A live scene
    and a recording of it share the key, so loading a new live demo keeps the drawn
    scene instead of sending every mesh again."""
    variant = str(meta.extra.get("variant", "default"))
    return ("task", meta.task, variant, repr(meta.extra.get("init")))


def for_recording(
    meta: RecordingMeta, scene_xml: str | None, assets: Mapping[str, bytes] | None = None
) -> SceneModel | None:
    """The model a recording was made in, or None when it cannot be built (logged):
    the task's scene, else the stored MJCF with its stored `assets`."""
    variant = str(meta.extra.get("variant", "default"))
    init = meta.extra.get("init")
    if meta.task in task_names():
        try:
            with _ENV_LOCK:
                env = _task_env(meta.task, variant)
                if isinstance(init, dict):
                    env.task.reset(env.model, env.data, init)  # fixtures such as a goal marker
                return SceneModel(env.model, scene_key(meta))
        except (DexForceError, KeyError, TypeError, ValueError) as exc:
            log.warning("cannot rebuild the %s scene (%s); trying the stored MJCF", meta.task, exc)
    if scene_xml:
        try:
            model = model_from_scene_xml(scene_xml, assets=assets)
            return SceneModel(model, ("xml", hash(scene_xml)))
        except DexForceError as exc:
            log.warning("cannot draw %s: %s", meta.task, exc)
    return None


@functools.lru_cache(maxsize=8)
def _task_env(task: str, variant: str) -> TaskEnv:
    return TaskEnv(task, variant)


def _free_joint_qposadr(model: mujoco.MjModel, body_name: str) -> int | None:
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body_name)
    if bid < 0 or model.body_jntnum[bid] < 1:
        return None
    jid = model.body_jntadr[bid]
    if model.jnt_type[jid] != mujoco.mjtJoint.mjJNT_FREE:
        return None
    return int(model.jnt_qposadr[jid])
