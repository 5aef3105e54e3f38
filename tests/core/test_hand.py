import mujoco
import numpy as np
import pytest

from dexforce_core.errors import ConfigError
from dexforce_core.hand import FINGERS, Hand, HandCfg, WristCamera, build_hand_spec
from dexforce_core.sim import Sim

Q0 = np.array([0, 0.6, 0.6, 0.5] * 3 + [1.0, 0.6, 0.5, 0.5])


@pytest.fixture(scope="module")
def model():
    return build_hand_spec(HandCfg(table=False)).compile()


def test_scene_has_motors_sensors_sites_camera(model):
    hand = Hand(model)
    assert model.ncam == 1 and model.camera("wrist").id == 0
    for f in FINGERS:
        assert model.sensor(f"{f}_force").dim == 3
        assert model.sensor(f"{f}_torque").dim == 3
    # every hand joint clamps its total actuator torque at the Allegro limit
    np.testing.assert_allclose(hand.torque_limit, 0.7)
    assert model.actuator_gaintype[hand.act_ids].tolist() == [0] * 16  # fixed gain: motors
    assert np.all(model.actuator_biastype[hand.act_ids] == 0)


def test_fingertip_jacobian_matches_finite_differences(model):
    hand = Hand(model)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    lo, hi = model.jnt_range[:16, 0], model.jnt_range[:16, 1]
    for _ in range(3):
        q = lo + (hi - lo) * rng.uniform(0.2, 0.8, 16)
        hand.set_q(data, q)
        mujoco.mj_forward(model, data)
        J = hand.tip_jacobians(data, hand.all).copy()  # (4, 3, nv)
        eps = 1e-6
        for k, dofs in enumerate(hand.all.dofs):
            for j, dof in enumerate(dofs):
                dq = np.zeros(16)
                dq[4 * k + j] = eps
                hand.set_q(data, q + dq)
                mujoco.mj_kinematics(model, data)
                xp = hand.tip_pos(data, hand.all)[k].copy()
                hand.set_q(data, q - dq)
                mujoco.mj_kinematics(model, data)
                xm = hand.tip_pos(data, hand.all)[k].copy()
                np.testing.assert_allclose(J[k, :, dof], (xp - xm) / (2 * eps), atol=1e-6)


def test_tared_wrench_is_zero_at_rest(model):
    hand = Hand(model)
    sim = Sim(model)
    hand.set_q(sim.data, Q0)
    sim.forward()
    from dexforce_core.control import ImpedanceController

    ImpedanceController(hand, ["ff"], posture=Q0).start(sim.data)
    for _ in range(60):
        sim.step(8)
    f, m = hand.wrench(sim.data, hand.all)
    np.testing.assert_allclose(f, 0.0, atol=0.02)  # tip weight is ~0.07 N before taring
    np.testing.assert_allclose(m, 0.0, atol=1e-3)


@pytest.mark.parametrize("names", [(), ("ff", "ff"), ("index",), ("ff", "xx")])
def test_bad_finger_names(model, names):
    with pytest.raises(ConfigError, match="finger"):
        Hand(model).fingers(names)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(timestep=float("nan")),
        dict(timestep=-1.0),
        dict(torque_limit=0.0),
        dict(palm_pos=(0, 0)),
        dict(palm_pos=(0, float("inf"), 0)),
    ],
)
def test_bad_hand_cfg(kwargs):
    with pytest.raises(ConfigError):
        HandCfg(**kwargs)


def test_wrist_camera_renders_workspace():
    model = build_hand_spec(HandCfg()).compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with WristCamera(model, size=128) as cam:
        img = cam.render(data)
    assert img.shape == (128, 128, 3) and img.dtype == np.uint8
    assert img.std() > 5  # table, fingers and background: not a blank frame
    with pytest.raises(ConfigError, match="128 or 256"):
        WristCamera(model, size=100)
