"""Run a task: compile its scene, reset it from a seed, step it, read what the robot senses.

`TaskEnv` is the one path from a running simulation to a recording: `frame()` is the
current state as a recording `Frame` and `meta(stage, seed)` the `RecordingMeta` of a
recording of it. Stage-1 collection, Stage-2 replays, policy rollouts and live
teaching all record through these two.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from dexforce_core.constants import FRAME_HZ
from dexforce_core.control import ImpedanceCfg, ImpedanceController
from dexforce_core.hand import Hand, build_hand_spec, in_contact, scene_assets
from dexforce_core.kinds import Stage
from dexforce_core.operator import KinestheticOperator, OperatorCfg
from dexforce_core.recording import Frame, RecordingMeta
from dexforce_core.sim import Sim
from dexforce_core.tasks.base import Outcome
from dexforce_core.tasks.registry import get_task
from dexforce_core.validate import choice

SETTLE_S = 0.3


class TaskEnv:
    """One simulated instance of a task.

    Frames are 1/30 s; the physics runs `steps_per_frame` steps per frame. Time restarts
    at 0 after each reset (the settle phase is not recorded).
    """

    def __init__(self, task: str, variant: str = "default"):
        self.task = get_task(task)
        self.info = self.task.info
        self.variant = choice("variant", variant, self.info.variants)
        spec = build_hand_spec(self.task.hand_cfg)
        self.task.build(spec, self.variant)
        self.model = spec.compile()
        self.scene_xml = spec.to_xml()
        self.scene_assets = scene_assets(self.scene_xml)  # the meshes it names, for recordings
        self.hand = Hand(self.model)
        self.sim = Sim(self.model)
        self.data = self.sim.data
        self.fs = self.hand.fingers(self.info.fingers)
        self.steps_per_frame = int(round(1.0 / (FRAME_HZ * self.model.opt.timestep)))
        self.object_bodies = {n: self.model.body(n).id for n in self.task.object_names}
        self.init: dict = {}
        self.controller: ImpedanceController | None = None
        self.operator: KinestheticOperator | None = None

    @property
    def frame_dt(self) -> float:
        return self.steps_per_frame * self.model.opt.timestep

    def reset(self, seed: int | None = None, init: dict | None = None) -> dict:
        """Sample (from `seed`) or apply (`init`) an initial configuration, settle it with
        the fingers holding the task posture, and restart time at 0. Returns the init."""
        if init is None:
            init = self.task.sample(np.random.default_rng(seed), self.variant)
        mujoco.mj_resetData(self.model, self.data)
        self.hand.set_q(self.data, self.task.posture)
        self.task.reset(self.model, self.data, init)
        self.sim.forward()
        hold = ImpedanceController(self.hand, (), posture=self.task.posture)
        hold.start(self.data)
        self.sim.step(int(SETTLE_S / self.model.opt.timestep))
        self.data.time = 0.0
        self.init = init
        self.controller = self.operator = None
        return init

    def use_impedance(self, cfg: ImpedanceCfg = ImpedanceCfg()) -> ImpedanceController:
        """Stage 2 / rollouts: the used fingers under impedance, targets at the tips."""
        self.operator = None
        self.data.qfrc_applied[:] = 0.0
        self.controller = ImpedanceController(
            self.hand, self.info.fingers, cfg, posture=self.task.posture
        )
        self.controller.start(self.data)
        return self.controller

    def use_operator(self, cfg: OperatorCfg = OperatorCfg()) -> KinestheticOperator:
        """Kinesthetic teaching: motors only compensate gravity on the used fingers (the
        other fingers hold the posture); the operator's grip springs move them."""
        self.controller = ImpedanceController(
            self.hand, (), posture=self.task.posture, free=self.info.fingers
        )
        self.controller.start(self.data)
        self.operator = KinestheticOperator(self.model, self.hand, self.info.fingers, cfg)
        self.operator.set_goal(self.tips())
        return self.operator

    def tips(self) -> np.ndarray:
        return self.data.site_xpos[self.fs.tip_site].copy()

    def step(self, n_steps: int, per_step: Callable[[float], None] | None = None) -> None:
        """Advance `n_steps` physics steps. With an operator, its springs act every physics
        step, and `per_step(t)` (if given) runs before each step to move its goals."""
        if self.operator is None and per_step is None:
            self.sim.step(n_steps)
            return
        for _ in range(n_steps):
            if per_step is not None:
                per_step(self.data.time)
            if self.operator is not None:
                self.operator.apply(self.data)
            self.sim.step(1)

    def step_frame(self, per_step: Callable[[float], None] | None = None) -> None:
        """Advance one 30 Hz frame (see `step`)."""
        self.step(self.steps_per_frame, per_step)

    def sense(self) -> dict[str, np.ndarray]:
        """What the robot senses now, for the used fingers: x_o, f, moment (n, 3), contact (n,),
        q, qd, tau (16,)."""
        f, moment = self.hand.wrench(self.data, self.fs)
        return {
            "x_o": self.tips(),
            "f": f,
            "moment": moment,
            "contact": in_contact(f),
            "q": self.hand.q(self.data),
            "qd": self.hand.qd(self.data),
            "tau": self.hand.tau(self.data),
        }

    def object_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        d = self.data
        return {n: (d.xpos[b].copy(), d.xquat[b].copy()) for n, b in self.object_bodies.items()}

    def frame(
        self,
        *,
        operator: np.ndarray | None = None,
        targets: np.ndarray | None = None,
        image: np.ndarray | None = None,
    ) -> Frame:
        """The current state as a recording frame: what the robot senses, the object and
        hand-link poses, and the given extras (operator grip points or commanded targets,
        (n, 3) m; a wrist image)."""
        s = self.sense()
        pos, quat = self.hand.link_poses(self.data)
        return Frame(
            t=float(self.data.time),
            x_o=s["x_o"],
            f=s["f"],
            moment=s["moment"],
            contact=s["contact"],
            q=s["q"],
            qd=s["qd"],
            tau=s["tau"],
            targets=targets,
            operator=operator,
            objects=self.object_poses(),
            links={n: (pos[i], quat[i]) for i, n in enumerate(self.hand.link_names)},
            image=image,
        )

    def meta(
        self,
        stage: Stage,
        seed: int,
        *,
        init: dict | None = None,
        k_f: float | None = None,
        source_id: str | None = None,
        extra: dict | None = None,
    ) -> RecordingMeta:
        """The metadata of a recording of this scene: task, fingers, rates, the gains of
        the current controller, and the initial configuration (`init`, default the last
        reset's) and variant in `extra`, which any replay needs."""
        gains = self.controller.cfg if self.controller is not None else ImpedanceCfg()
        return RecordingMeta(
            task=self.info.name,
            seed=seed,
            stage=stage,
            fingers=self.info.fingers,
            rate_hz=FRAME_HZ,
            timestep=float(self.model.opt.timestep),
            k_p=gains.k_p,
            k_v=gains.k_v,
            k_f=k_f,
            source_id=source_id,
            extra={"init": self.init if init is None else init, "variant": self.variant}
            | (extra or {}),
        )

    def outcome(self) -> Outcome:
        return self.task.outcome(self.model, self.data, self.init)
