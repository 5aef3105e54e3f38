"""Physics speed with and without the impedance controller, measured in one run.

`raw_step_hz`: plain `mj_step` of a task scene. `impedance_step_hz`: the same physics
with every finger under Cartesian impedance and new targets each 30 Hz frame (the
control law runs inside MuJoCo's actuator pipeline at every physics step).
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from dexforce_core.control import ImpedanceController
from dexforce_core.hand import Hand, HandCfg, build_hand_spec
from dexforce_core.sim import Sim

STEPS_PER_FRAME = 16


def _scene() -> mujoco.MjModel:
    """The hand over the table with a 3 cm cube under the index finger (slide-cube-like)."""
    spec = build_hand_spec(HandCfg())
    cube = spec.worldbody.add_body(name="cube", pos=[0.07, 0.05, 0.015])
    cube.add_freejoint()
    cube.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.015] * 3, mass=0.05)
    return spec.compile()


def run(seconds: float = 3.0, quick: bool = False) -> dict:
    seconds = 0.5 if quick else seconds
    model = _scene()
    q0 = np.array([0, 0.6, 0.6, 0.5] * 3 + [1.0, 0.6, 0.5, 0.5])
    frames = max(1, int(seconds * 30))
    hand = Hand(model)

    data = mujoco.MjData(model)
    hand.set_q(data, q0)
    t0 = time.perf_counter()
    for _ in range(frames):
        mujoco.mj_step(model, data, STEPS_PER_FRAME)
    raw_hz = frames * STEPS_PER_FRAME / (time.perf_counter() - t0)

    sim = Sim(model)
    hand.set_q(sim.data, q0)
    sim.forward()
    ctl = ImpedanceController(hand, ("ff", "mf", "rf", "th"), posture=q0)
    ctl.start(sim.data)
    x0 = hand.tip_pos(sim.data, hand.all).copy()
    t0 = time.perf_counter()
    for k in range(frames):
        ctl.set_targets(sim.data, x0 + np.array([0.0, 0.0, -0.003 * np.sin(0.2 * k)]))
        sim.step(STEPS_PER_FRAME)
    imp_hz = frames * STEPS_PER_FRAME / (time.perf_counter() - t0)
    return {
        "raw_step_hz": round(raw_hz),
        "impedance_step_hz": round(imp_hz),
        "ratio": round(imp_hz / raw_hz, 3),
        "timestep_s": model.opt.timestep,
        "controller_rate_hz": round(1.0 / model.opt.timestep),
        "realtime_factor": round(imp_hz * model.opt.timestep, 1),
    }
