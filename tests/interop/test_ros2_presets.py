"""The presets against the drivers' URDFs (data/allegro_urdf_joints.json) and Menagerie.

For each preset: its joint names are the URDF's 16 revolute joints, each mapped onto the
studio joint with the same axis and range; its fingertip frames and their offsets on the
distal links are the URDF's; and forward kinematics of the URDF and of the studio's
model put those fingertip frames at the same place in the palm frame for random angles:
exactly for the simlab URDF (Menagerie's model comes from it), within the measured
1.54 mm for Wonik's ROS 2 URDF, whose index and ring bases sit 1.542 mm and middle base
0.7 mm higher on the palm (and whose thumb tip frame sits at 26.7 mm on the distal link,
like the fingers', where simlab's is at 42.3 mm).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from urdf_chain import link_in, urdf

from dexforce_core.hand import HandCfg, build_hand_spec
from dexforce_core.interop import load_map
from dexforce_core.interop.ros2_map import STUDIO_JOINTS

PRESETS = ("wonik_ros2", "simlab_v4")
PALM = {"wonik_ros2": "ah_palm_link", "simlab_v4": "palm_link"}


def test_the_presets_are_the_closed_set_of_kinds() -> None:
    from dexforce_core.interop import PRESETS
    from dexforce_core.kinds import ROS2_PRESETS

    assert tuple(PRESETS) == ROS2_PRESETS and set(PRESETS) == set(PALM)


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return build_hand_spec(HandCfg(table=False)).compile()


def _joints(preset: str) -> dict[str, dict]:
    return {j["name"]: j for j in urdf(preset)["joints"]}


@pytest.mark.parametrize("preset", PRESETS)
def test_joint_names_axes_and_ranges_match(preset: str, model: mujoco.MjModel) -> None:
    rmap = load_map(preset=preset)
    joints = _joints(preset)
    revolute = {n for n, j in joints.items() if j["type"] == "revolute"}
    assert set(rmap.joints) == revolute and len(revolute) == 16
    assert sorted(rmap.joints.values()) == sorted(STUDIO_JOINTS)
    for bag_name, studio in rmap.joints.items():
        j, jid = joints[bag_name], model.joint(studio).id
        axis = np.array(j["axis"]) / np.linalg.norm(j["axis"])
        np.testing.assert_allclose(model.jnt_axis[jid], axis, atol=1e-9, err_msg=bag_name)
        np.testing.assert_allclose(model.jnt_range[jid], j["limit"], atol=1e-3, err_msg=bag_name)


@pytest.mark.parametrize("preset", PRESETS)
def test_tip_frames_are_the_urdf_fixed_tips(preset: str) -> None:
    rmap = load_map(preset=preset)
    by_name = _joints(preset)
    joints = list(by_name.values())
    by_child = {j["child"]: j for j in joints}
    distal_of = {s[:2]: by_name[n]["child"] for n, s in rmap.joints.items() if s.endswith("j3")}
    assert rmap.palm_frame == PALM[preset]
    assert any(j["child"] == rmap.palm_frame or j["parent"] == rmap.palm_frame for j in joints)
    for f, fmap in rmap.fingers.items():
        tip = by_child[fmap.tf_frame]
        assert tip["type"] == "fixed"
        assert tip["parent"] == distal_of[f], f
        np.testing.assert_allclose(fmap.tf_point, tip["xyz"], atol=1e-9)
        assert tip["rpy"] == [0.0, 0.0, 0.0]


def _studio_tip_in_palm(model, data, studio_q: dict[str, float], f: str, point) -> np.ndarray:
    for name, q in studio_q.items():
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = q
    mujoco.mj_kinematics(model, data)
    d, palm = model.body(f"{f}_distal").id, model.body("palm").id
    R_p, p_p = data.xmat[palm].reshape(3, 3), data.xpos[palm]
    p = data.xpos[d] + data.xmat[d].reshape(3, 3) @ np.asarray(point)
    return R_p.T @ (p - p_p)


@pytest.mark.parametrize(("preset", "tol_m"), [("simlab_v4", 1e-6), ("wonik_ros2", 1.6e-3)])
def test_urdf_and_studio_kinematics_agree(preset: str, tol_m: float, model) -> None:
    rmap = load_map(preset=preset)
    joints = _joints(preset)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    worst: dict[str, float] = {}
    for _ in range(20):
        bag_q = {n: rng.uniform(*joints[n]["limit"]) for n in rmap.joints}
        studio_q = {rmap.joints[n]: q for n, q in bag_q.items()}
        for f, fmap in rmap.fingers.items():
            _, p_urdf = link_in(preset, bag_q, fmap.tf_frame, rmap.palm_frame)
            p_studio = _studio_tip_in_palm(model, data, studio_q, f, fmap.tf_point)
            worst[f] = max(worst.get(f, 0.0), float(np.linalg.norm(p_urdf - p_studio)))
    assert max(worst.values()) < tol_m, worst
    if preset == "wonik_ros2":  # the known offsets of the finger bases, nothing more
        assert worst["th"] < 1e-6
        assert worst["ff"] == pytest.approx(1.542e-3, abs=2e-5)
        assert worst["mf"] == pytest.approx(0.7e-3, abs=2e-5)


def test_a_swapped_finger_is_centimetres_off(model) -> None:
    """What the /tf cross-check relies on: mapping index joints onto the middle finger
    moves that fingertip by centimetres."""
    rmap = load_map(preset="simlab_v4")
    joints = _joints("simlab_v4")
    data = mujoco.MjData(model)
    rng = np.random.default_rng(2)
    bag_q = {n: rng.uniform(*joints[n]["limit"]) for n in rmap.joints}
    flip = {"ff": "mf", "mf": "ff"}
    swapped = {flip.get(s[:2], s[:2]) + s[2:]: bag_q[n] for n, s in rmap.joints.items()}
    _, p_urdf = link_in("simlab_v4", bag_q, rmap.fingers["ff"].tf_frame, "palm_link")
    p_studio = _studio_tip_in_palm(model, data, swapped, "ff", rmap.fingers["ff"].tf_point)
    assert np.linalg.norm(p_urdf - p_studio) > 0.03
