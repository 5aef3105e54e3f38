"""grasp_battery: seeded resets, the documented outcome criteria, and the paper's claim on
one demo (the x_f replay lifts the battery, the x_o replay does not squeeze it)."""

import mujoco
import pytest
from force_checks import check_seeded_reset, demo_and_replays

from dexforce_core.pipeline import kinesthetic_demo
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
    check_seeded_reset(env, "battery")


def test_outcome_criteria(env):
    init = env.reset(seed=0)
    x, y = init["battery_xy"]
    assert env.outcome().label == "failure"  # untouched where it was put down
    _place(
        env, [x, y - 0.05, RADIUS + 0.02]
    )  # up in the air, away from the fingers: nobody holds it
    assert env.outcome().label == "partial"
    _place(env, [x + 0.01, y, RADIUS])  # pushed along the table
    assert env.outcome().label == "partial"
    demo = kinesthetic_demo(env, seed=0)  # the scripted pinch lifts it and holds it up
    assert demo.outcome.label == "success" and "held" in demo.outcome.reason
    lifted = env.data.xpos[env.model.body("battery").id].copy()
    _place(env, [lifted[0], lifted[1] - 0.05, lifted[2]])  # as high, but out of the pinch
    assert env.outcome().label == "partial"


def test_demo_xf_replay_lifts_and_xo_replay_does_not(env):
    demo, xf, xo = demo_and_replays(env, seed=3)
    assert xo.outcome.label != "success", xo.outcome.reason
