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
    outcome = env.outcome()  # a hand that only held still has done none of the tasks
    assert outcome.label == "failure" and outcome.reason, outcome
    info = env.info
    assert info.fingers and info.success and info.partial and info.image_size in (128, 256)


def test_unknown_task_and_variant():
    with pytest.raises(NotFoundError, match="known tasks: .*slide_cube"):
        get_task("slide_bube")
    with pytest.raises(ConfigError, match="variant"):
        TaskEnv("slide_cube", "huge")


def test_list_tasks_is_the_six_task_suite():
    fingers = {i.name: i.fingers for i in list_tasks()}
    one, two = ("ff",), ("ff", "th")
    assert fingers == {
        "slide_cube": one,
        "reorient_smiley": one,
        "flip_box": one,
        "open_airpods": two,
        "grasp_battery": two,
        "unscrew_nut": two,
    }
    variants = {i.name: i.variants for i in list_tasks() if i.variants != ("default",)}
    assert variants == {"flip_box": ("default", "heavy"), "unscrew_nut": ("default", "ood")}
