"""Every registered task builds, resets from a seed deterministically and steps without NaN."""

import numpy as np
import pytest

from dexforce_core.errors import ConfigError, NotFoundError
from dexforce_core.tasks import TaskEnv, get_task, list_tasks, task_names


@pytest.mark.parametrize("name", task_names())
def test_task_builds_resets_and_steps(name):
    env = TaskEnv(name)
    a = env.reset(seed=3)
    poses_a = {k: np.concatenate(v) for k, v in env.object_poses().items()}
    b = env.reset(seed=3)
    poses_b = {k: np.concatenate(v) for k, v in env.object_poses().items()}
    assert a == b
    for k in poses_a:
        np.testing.assert_array_equal(poses_a[k], poses_b[k])
    assert env.reset(seed=4) != a
    env.use_impedance()
    for _ in range(15):
        env.step_frame()
    assert np.all(np.isfinite(env.data.qpos)) and np.all(np.isfinite(env.data.qvel))
    assert env.outcome().label in ("success", "partial", "failure")
    info = env.info
    assert info.fingers and info.success and info.partial and info.image_size in (128, 256)


def test_unknown_task_and_variant():
    with pytest.raises(NotFoundError, match="known tasks: .*slide_cube"):
        get_task("slide_bube")
    with pytest.raises(ConfigError, match="variant"):
        TaskEnv("slide_cube", "huge")


def test_list_tasks_has_one_finger_suite():
    names = {i.name for i in list_tasks()}
    assert "slide_cube" in names
