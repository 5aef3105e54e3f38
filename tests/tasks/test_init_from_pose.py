"""`Task.init_from_pose`: the object where `reset` puts it gives back the configuration."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from dexforce_core.errors import ConfigError
from dexforce_core.hand import build_hand_spec
from dexforce_core.tasks import get_task

PLANAR = ("slide_cube", "reorient_smiley", "flip_box", "open_airpods", "grasp_battery")


def _object_pose(name: str, variant: str, init: dict) -> tuple[np.ndarray, np.ndarray]:
    task = get_task(name)
    spec = build_hand_spec(task.hand_cfg)
    task.build(spec, variant)
    model = spec.compile()
    data = mujoco.MjData(model)
    task.reset(model, data, init)
    mujoco.mj_kinematics(model, data)
    body = model.body(task.object_names[0]).id
    return data.xpos[body].copy(), data.xquat[body].copy()


@pytest.mark.parametrize("name", PLANAR)
def test_the_pose_reset_sets_gives_the_init_back(name: str) -> None:
    task = get_task(name)
    for variant in task.info.variants:
        for seed in (0, 7):
            init = task.sample(np.random.default_rng(seed), variant)
            got = task.init_from_pose(*_object_pose(name, variant, init), variant)
            assert set(got) == set(init) == set(task.init_keys(variant))
            for key, value in init.items():
                np.testing.assert_allclose(got[key], value, atol=1e-9, err_msg=f"{name} {key}")


def test_unscrew_nut_asks_for_its_configuration() -> None:
    with pytest.raises(ConfigError, match="object.init .*screwed_deg"):
        get_task("unscrew_nut").init_from_pose(np.zeros(3), np.array([1.0, 0, 0, 0]), "default")
