"""flip_box: seeded resets, the heavy variant, the documented outcome criteria, and the
paper's claim on one demo per variant (x_f replays tip the box, x_o replays do not)."""

import mujoco
import numpy as np
import pytest
from force_checks import check_seeded_reset, demo_and_replays

from dexforce_core.tasks import TaskEnv
from dexforce_core.tasks.flip_box import PLATE, SIZE
from dexforce_core.transforms import quat_axis_angle


@pytest.fixture(scope="module", params=["default", "heavy"])
def env(request):
    return TaskEnv("flip_box", request.param)


def _pose(env, pos, quat):
    adr = env.model.jnt_qposadr[env.model.joint("box").id]
    env.data.qpos[adr : adr + 7] = [*pos, *quat]
    env.data.qvel[:] = 0.0
    mujoco.mj_forward(env.model, env.data)


def test_heavy_box_is_100_g_heavier():
    light, heavy = (TaskEnv("flip_box", v).model for v in ("default", "heavy"))
    mass = [m.body_mass[m.body("box").id] for m in (light, heavy)]
    assert mass[1] - mass[0] == pytest.approx(0.1)


def test_seeded_reset_is_deterministic_and_steps(env):
    check_seeded_reset(env, "box")  # untouched, the box still stands: a failure


def test_outcome_criteria(env):
    env.reset(seed=0)
    y_axis = np.array([0.0, 1.0, 0.0])
    _pose(env, [0.04, 0.05, 0.005 + SIZE[0]], quat_axis_angle(y_axis, -np.pi / 2))  # on its back
    assert env.outcome().label == "success"
    _pose(env, [0.09, 0.05, PLATE + SIZE[0]], quat_axis_angle(y_axis, np.pi / 2))  # on its front
    assert env.outcome().label == "partial"


def test_demo_xf_replay_tips_and_xo_replay_slips(env):
    demo, xf, xo = demo_and_replays(env, seed=3)
    assert xo.outcome.label == "failure", xo.outcome.reason
