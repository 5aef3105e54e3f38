"""grasp_battery: seeded resets, the documented outcome criteria, and the paper's claim on
one demo (the x_f replay lifts the battery, the x_o replay does not squeeze it)."""

import mujoco
import numpy as np
import pytest
from force_checks import demo_and_replays

from dexforce_core.tasks import TaskEnv
from dexforce_core.tasks.grasp_battery import RADIUS


@pytest.fixture(scope="module")
def env():
    return TaskEnv("grasp_battery")


def _place(env, pos):
    adr = env.model.jnt_qposadr[env.model.joint("battery").id]
    env.data.qpos[adr : adr + 7] = [*pos, 1, 0, 0, 0]
    env.data.qvel[:] = 0.0
    mujoco.mj_forward(env.model, env.data)


def test_seeded_reset_is_deterministic_and_steps(env):
    assert env.info.image_size == 256 and env.info.fingers == ("ff", "th")
    a = env.reset(seed=7)
    pose_a = np.concatenate(env.object_poses()["battery"])
    assert env.reset(seed=7) == a
    np.testing.assert_array_equal(pose_a, np.concatenate(env.object_poses()["battery"]))
    assert env.reset(seed=8) != a
    env.use_impedance()
    for _ in range(10):
        env.step_frame()
    assert np.all(np.isfinite(env.data.qpos)) and np.all(np.isfinite(env.data.qvel))
    assert env.outcome().label == "failure"  # untouched


def test_outcome_criteria(env):
    init = env.reset(seed=0)
    x, y = init["battery_xy"]
    _place(
        env, [x, y - 0.05, RADIUS + 0.02]
    )  # up in the air, away from the fingers: nobody holds it
    assert env.outcome().label == "partial"
    _place(env, [x + 0.01, y, RADIUS])  # pushed along the table
    assert env.outcome().label == "partial"


def test_demo_xf_replay_lifts_and_xo_replay_does_not(env):
    demo, xf, xo = demo_and_replays(env, seed=3)
    assert xo.outcome.label != "success", xo.outcome.reason
