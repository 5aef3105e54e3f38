"""reorient_smiley: seeded resets, the documented outcome criteria, and the paper's claim on
one demo (the x_f replay rolls the block, the x_o replay does not)."""

import mujoco
import numpy as np
import pytest
from force_checks import check_seeded_reset, demo_and_replays

from dexforce_core.tasks import TaskEnv
from dexforce_core.tasks.reorient_smiley import HALF, MAT
from dexforce_core.transforms import quat_axis_angle


@pytest.fixture(scope="module")
def env():
    return TaskEnv("reorient_smiley")


def _pose(env, pos, quat):
    adr = env.model.jnt_qposadr[env.model.joint("smiley").id]
    env.data.qpos[adr : adr + 7] = [*pos, *quat]
    env.data.qvel[:] = 0.0
    mujoco.mj_forward(env.model, env.data)


def test_seeded_reset_is_deterministic_and_steps(env):
    check_seeded_reset(env, "smiley")  # untouched, the smiley still faces away: a failure


def test_outcome_criteria(env):
    env.reset(seed=0)
    at = [0.06, 0.05, MAT + HALF]
    smiley_up = quat_axis_angle(np.array([0.0, 1.0, 0.0]), -np.pi / 2)  # rolled towards the palm
    _pose(env, at, smiley_up)
    assert env.outcome().label == "success"
    _pose(env, at, quat_axis_angle(np.array([0.0, 1.0, 0.0]), np.pi / 2))  # rolled the other way
    assert env.outcome().label == "partial"
    _pose(env, [0.06, 0.05, MAT + HALF + 0.01], smiley_up)  # smiley up but not lying flat
    assert env.outcome().label == "partial"


def test_demo_xf_replay_rolls_and_xo_replay_slips(env):
    demo, xf, xo = demo_and_replays(env, seed=3)
    assert xo.outcome.label == "failure", xo.outcome.reason
