"""A stepped simulation of a hand scene with a divergence guard.

MuJoCo auto-resets on some warnings and ignores NaN controls silently; `Sim` checks
for NaN/Inf state, new MuJoCo warnings, time going backwards and a kinetic-energy
blow-up, and raises `SimulationDivergedError` with the reason. Cheap checks (time,
energy, which also catches NaN) run after every `step` call, the others every
`GuardCfg.check_every` ticks, which also keep the state of that moment in `history`.

When the guard trips, the kept states and the diverged one are written to an `.npz`
file that the error names (`read_divergence_dump` reads it back; `Sim.set_state`
restores a state), so a divergence found in a sweep of hundreds of replays can be
stepped through afterwards.
"""

from __future__ import annotations

import collections
import dataclasses
import itertools
import logging
import os
import tempfile
import time
from pathlib import Path
from typing import NoReturn

import mujoco
import numpy as np

from dexforce_core.errors import SimulationDivergedError
from dexforce_core.validate import check_int, finite_float

log = logging.getLogger(__name__)

DUMPS_KEPT = 20
"""Divergence dumps kept per folder; older ones are deleted when a new one is written."""
_dump_counter = itertools.count()


@dataclasses.dataclass(frozen=True)
class GuardCfg:
    """When the guard trips and what it keeps.

    Attributes:
        max_kinetic_energy: J; a hand pushing small objects stays far below.
        check_every: `step` calls between the slower checks (>= 1).
        history: states kept (one per slower check) for the divergence dump.
        dump_dir: where divergence dumps go; None: `<system temp>/dexforce-divergence`.
    """

    max_kinetic_energy: float = 2.0
    check_every: int = 8
    history: int = 8
    dump_dir: str | None = None

    def __post_init__(self) -> None:
        finite_float("max_kinetic_energy (J)", self.max_kinetic_energy, lo=1e-9)
        check_int("check_every", self.check_every, lo=1)
        check_int("history", self.history, lo=0, hi=10_000)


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
        self._warn_seen = self._warning_counts()
        self._ticks = 0

    @property
    def time(self) -> float:
        return float(self.data.time)

    def forward(self) -> None:
        mujoco.mj_forward(self.model, self.data)
        self._warn_seen = self._warning_counts()
        self.history.clear()

    def get_state(self) -> np.ndarray:
        """The integration state (`STATE_SPEC`): time, qpos, qvel, act, ..."""
        state = np.empty(mujoco.mj_stateSize(self.model, self.STATE_SPEC))
        mujoco.mj_getState(self.model, self.data, state, self.STATE_SPEC)
        return state

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from `get_state` (or a divergence dump) and recompute."""
        mujoco.mj_setState(self.model, self.data, np.asarray(state, float), self.STATE_SPEC)
        self.forward()

    def step(self, nstep: int = 1) -> None:
        """Advance `nstep` physics steps with the current controls (held); then check for
        divergence. Raises SimulationDivergedError."""
        m, d = self.model, self.data
        t0 = d.time
        if not np.isfinite(d.ctrl).all():
            self._diverged_with(f"non-finite motor command at t={t0:.3f}s")
        mujoco.mj_step(m, d, nstep)
        kinetic = d.energy[1]
        if not (d.time > t0 and kinetic < self.guard.max_kinetic_energy):
            self._diverged(t0, kinetic)
        self._ticks += 1
        if self._ticks % self.guard.check_every == 0:
            self._slow_check(t0)

    def _diverged(self, t0: float, kinetic: float) -> NoReturn:
        if not (np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel))):
            self._diverged_with(f"NaN/Inf in the state at t={t0:.3f}s")
        if self.data.time <= t0:
            self._slow_check(t0)  # a warning-triggered auto-reset names its warning
            self._diverged_with(f"simulation time went backwards at t={t0:.3f}s (auto-reset)")
        self._diverged_with(
            f"kinetic energy {kinetic:.3g} J exceeds {self.guard.max_kinetic_energy} J "
            f"at t={t0:.3f}s"
        )

    def _warning_counts(self) -> list[int]:
        return [int(w.number) for w in self._warn]

    def _slow_check(self, t0: float) -> None:
        counts = self._warning_counts()
        new = [
            i for i, (n, seen) in enumerate(zip(counts, self._warn_seen, strict=True)) if n > seen
        ]
        if new:
            self._warn_seen = counts
            names = ", ".join(mujoco.mjtWarning(i).name for i in new)
            self._diverged_with(f"MuJoCo warning by t={t0:.3f}s: {names}")
        if self.guard.history:
            self.history.append((t0, self.get_state()))

    def _diverged_with(self, reason: str) -> NoReturn:
        path = self._dump()
        where = f"; the last states are saved in {path}" if path is not None else ""
        raise SimulationDivergedError(reason + where)

    def _dump(self) -> Path | None:
        """Write the kept states and the current one; None when there is nothing to keep
        or the file cannot be written (the divergence is still reported)."""
        if not self.guard.history:
            return None
        kept = [*self.history, (float(self.data.time), self.get_state())]
        folder = Path(self.guard.dump_dir or Path(tempfile.gettempdir()) / "dexforce-divergence")
        path = folder / f"{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}-{next(_dump_counter)}.npz"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(
                path,
                times=np.array([t for t, _ in kept]),
                states=np.stack([s for _, s in kept]),
                state_spec=int(self.STATE_SPEC),
                timestep=float(self.model.opt.timestep),
            )
            for old in sorted(folder.glob("*.npz"), key=lambda p: p.stat().st_mtime)[:-DUMPS_KEPT]:
                old.unlink(missing_ok=True)
        except OSError as exc:
            log.warning("cannot save the diverged states to %s: %s", path, exc)
            return None
        return path


def read_divergence_dump(path: Path | str) -> tuple[np.ndarray, np.ndarray]:
    """(times (K,) s, states (K, S)) of a divergence dump, oldest first; the last row is
    the state in which the guard tripped. Restore one with `Sim.set_state`."""
    with np.load(path) as dump:
        return dump["times"].copy(), dump["states"].copy()
