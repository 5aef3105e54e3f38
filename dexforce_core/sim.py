"""A stepped simulation of a hand scene with a divergence guard.

MuJoCo auto-resets on some warnings and ignores NaN controls silently; `Sim` checks
for NaN/Inf state, new MuJoCo warnings, time going backwards and a kinetic-energy
blow-up, and raises `SimulationDivergedError` with the reason. Cheap checks (time,
energy, which also catches NaN) run after every `step` call, the others every
`GuardCfg.check_every` ticks; the last few states are kept in `history` for debugging.
"""

from __future__ import annotations

import collections
import dataclasses

import mujoco
import numpy as np

from dexforce_core.errors import SimulationDivergedError


@dataclasses.dataclass(frozen=True)
class GuardCfg:
    max_kinetic_energy: float = 2.0  # J; a hand pushing small objects stays far below
    check_every: int = 8  # `step` calls between the slower checks
    history: int = 8  # states kept (one per slow check)


class Sim:
    """Owns an `MjData` for a compiled model and steps it with a divergence guard.

    Args:
        model: compiled model (energy computation is switched on in it).
    """

    STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION

    def __init__(self, model: mujoco.MjModel, guard: GuardCfg = GuardCfg()):
        model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
        self.model = model
        self.data = mujoco.MjData(model)
        self.guard = guard
        self.history: collections.deque[tuple[float, np.ndarray]] = collections.deque(
            maxlen=guard.history
        )
        self._warn = [self.data.warning[i] for i in range(len(self.data.warning))]
        self._warn_total = 0
        self._ticks = 0

    @property
    def time(self) -> float:
        return float(self.data.time)

    def forward(self) -> None:
        mujoco.mj_forward(self.model, self.data)
        self._warn_total = self._warning_total()

    def get_state(self) -> np.ndarray:
        state = np.empty(mujoco.mj_stateSize(self.model, self.STATE_SPEC))
        mujoco.mj_getState(self.model, self.data, state, self.STATE_SPEC)
        return state

    def set_state(self, state: np.ndarray) -> None:
        mujoco.mj_setState(self.model, self.data, np.asarray(state, float), self.STATE_SPEC)
        self.forward()

    def step(self, nstep: int = 1) -> None:
        """Advance `nstep` physics steps with the current controls (held); then check for
        divergence. Raises SimulationDivergedError."""
        m, d = self.model, self.data
        t0 = d.time
        if not np.isfinite(d.ctrl).all():
            raise SimulationDivergedError(f"non-finite motor command at t={t0:.3f}s")
        mujoco.mj_step(m, d, nstep)
        kinetic = d.energy[1]
        if not (d.time > t0 and kinetic < self.guard.max_kinetic_energy):
            self._diverged(t0, kinetic)
        self._ticks += 1
        if self._ticks % self.guard.check_every == 0:
            self._slow_check(t0)

    def _diverged(self, t0: float, kinetic: float) -> None:
        if not (np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel))):
            raise SimulationDivergedError(f"NaN/Inf in the state at t={t0:.3f}s")
        if self.data.time <= t0:
            self._slow_check(t0)  # a warning-triggered auto-reset names its warning
            raise SimulationDivergedError(
                f"simulation time went backwards at t={t0:.3f}s (auto-reset)"
            )
        raise SimulationDivergedError(
            f"kinetic energy {kinetic:.3g} J exceeds {self.guard.max_kinetic_energy} J "
            f"at t={t0:.3f}s"
        )

    def _warning_total(self) -> int:
        return sum(w.number for w in self._warn)

    def _slow_check(self, t0: float) -> None:
        total = self._warning_total()
        if total > self._warn_total:
            names = [mujoco.mjtWarning(i).name for i, w in enumerate(self._warn) if w.number]
            self._warn_total = total
            raise SimulationDivergedError(f"MuJoCo warning by t={t0:.3f}s: {', '.join(names)}")
        self.history.append((t0, self.get_state()))
