import mujoco
import numpy as np
import pytest

from dexforce_core.control import (
    K_F_DEFAULT,
    ImpedanceCfg,
    ImpedanceController,
    force_informed_targets,
)
from dexforce_core.errors import ConfigError
from dexforce_core.hand import Hand, HandCfg, build_hand_spec
from dexforce_core.hand.scene import CONTACT_SOLIMP, CONTACT_SOLREF
from dexforce_core.sim import Sim

Q0 = np.array([0, 0.6, 0.6, 0.5] * 3 + [1.0, 0.6, 0.5, 0.5])
FRAME = 16  # physics steps per 30 Hz frame


def _setup(extra=None, fingers=("ff",)):
    spec = build_hand_spec(HandCfg(table=False))
    if extra:
        extra(spec)
    model = spec.compile()
    hand, sim = Hand(model), Sim(model)
    hand.set_q(sim.data, Q0)
    sim.forward()
    ctl = ImpedanceController(hand, fingers, posture=Q0)
    ctl.start(sim.data)
    return hand, sim, ctl


def test_actuators_apply_equation_1():
    hand, sim, ctl = _setup()
    d = sim.data
    rng = np.random.default_rng(1)
    for _ in range(5):
        d.qvel[:16] = rng.normal(0, 0.3, 16)
        x_d = hand.tip_pos(d, ctl.fs) + rng.normal(0, 0.002, (1, 3))
        ctl.set_targets(d, x_d)
        mujoco.mj_forward(sim.model, d)
        want = ctl.reference_torques(d, x_d)  # numpy J^T F + g
        got = d.qfrc_actuator[ctl.fs.dofs]
        np.testing.assert_allclose(got, np.clip(want, -0.7, 0.7), atol=1e-9)


def test_free_space_tracking():
    """A slow 1 cm line back and forth: the fingertip stays within 3 mm (mean 1.5 mm)."""
    hand, sim, ctl = _setup()
    x0 = hand.tip_pos(sim.data, ctl.fs)[0].copy()
    errors = []
    for k in range(120):  # 4 s
        t = sim.time
        x_d = x0 + np.array([0.0, 0.0, -0.005 * (1 - np.cos(2 * np.pi * 0.25 * t))])
        ctl.set_targets(sim.data, x_d[None])
        sim.step(FRAME)
        if k > 15:
            errors.append(np.linalg.norm(hand.tip_pos(sim.data, ctl.fs)[0] - x_d))
    assert np.max(errors) < 0.003 and np.mean(errors) < 0.0015


@pytest.mark.parametrize("depth", [0.004, 0.008])
def test_static_equilibrium_against_wall(depth):
    wall_top = 0.005

    def wall(spec):
        spec.worldbody.add_geom(
            name="wall",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.03, 0.03, 0.005],
            pos=[0.07, 0.055, 0.0],
            solref=CONTACT_SOLREF,
            solimp=CONTACT_SOLIMP,
        )

    hand, sim, ctl = _setup(wall)
    contact_z = wall_top + 0.012  # tip capsule radius 12 mm
    x_d = np.array([[0.07, 0.05, contact_z - depth]])
    ctl.set_targets(sim.data, x_d)
    for _ in range(90):
        sim.step(FRAME)
    f, _ = hand.wrench(sim.data, ctl.fs)
    total = np.zeros(3)
    wrench = np.zeros(6)
    for i in range(sim.data.ncon):
        c = sim.data.contact[i]
        mujoco.mj_contactForce(sim.model, sim.data, i, wrench)
        sign = 1.0 if sim.model.geom(c.geom1).name == "wall" else -1.0
        total += sign * c.frame.reshape(3, 3).T @ wrench[:3]  # force on the tip from the wall
    expected = ImpedanceCfg().k_p * depth
    assert abs(np.linalg.norm(total) - expected) < 0.1 * expected
    assert abs(np.linalg.norm(f) - expected) < 0.1 * expected
    assert f[0, 2] < -0.9 * np.linalg.norm(f)  # the fingertip pushes down, into the wall


def test_force_informed_targets():
    rng = np.random.default_rng(0)
    x_o, f = rng.normal(size=(50, 2, 3)), rng.normal(size=(50, 2, 3))
    x_f = force_informed_targets(x_o, f, K_F_DEFAULT)
    np.testing.assert_allclose(x_f - x_o, K_F_DEFAULT * f, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(force_informed_targets(x_o, f, 0.0), x_o)
    assert force_informed_targets(x_o[0], f[0]).shape == (2, 3)


@pytest.mark.parametrize("k_f", [-0.001, 0.06, float("nan"), float("inf"), "a"])
def test_k_f_out_of_range(k_f):
    with pytest.raises(ConfigError, match="k_f"):
        force_informed_targets(np.zeros((2, 1, 3)), np.zeros((2, 1, 3)), k_f)


@pytest.mark.parametrize("shapes", [((2, 1, 3), (2, 1, 2)), ((2, 1, 2), (2, 1, 2)), ((3,), (3,))])
def test_targets_wrong_shapes(shapes):
    with pytest.raises(ConfigError, match="shape"):
        force_informed_targets(np.zeros(shapes[0]), np.zeros(shapes[1]))


def test_targets_non_finite():
    x = np.zeros((2, 1, 3))
    x[1, 0, 2] = np.nan
    with pytest.raises(ConfigError, match="finite"):
        force_informed_targets(x, np.zeros((2, 1, 3)))


@pytest.mark.parametrize(
    "kwargs",
    [dict(k_p=-1.0), dict(k_v=float("nan")), dict(k_p=float("inf")), dict(posture_kp=-0.1)],
)
def test_bad_gains(kwargs):
    with pytest.raises(ConfigError):
        ImpedanceCfg(**kwargs)


def test_torques_respect_limits():
    hand, sim, ctl = _setup()
    ctl.set_targets(sim.data, hand.tip_pos(sim.data, ctl.fs) + np.array([[0.0, 0.0, -0.5]]))
    for _ in range(10):
        sim.step(FRAME)
        assert np.all(np.abs(hand.tau(sim.data)) <= 0.7 + 1e-9)
