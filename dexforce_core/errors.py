"""One exception root for the library; every message says what was wrong and what is allowed."""

from __future__ import annotations


class DexForceError(Exception):
    """Root of every error raised on purpose by DexForce Studio."""


class ConfigError(DexForceError, ValueError):
    """A parameter or input is invalid: non-finite, out of range, wrong shape, unknown name."""


class ModelUnavailableError(DexForceError):
    """The Allegro model could not be found offline nor downloaded."""


class SimulationDivergedError(DexForceError):
    """The simulation produced NaN/Inf, MuJoCo warnings or an energy blow-up."""


class RecordingError(DexForceError):
    """A recording is unreadable, corrupt, truncated or does not follow the contract."""


class StorageError(DexForceError):
    """Writing to disk failed (no space left, no permission, an I/O error); what was
    stored before is intact."""


class NotFoundError(DexForceError, KeyError):
    """A named thing (task, recording, job, checkpoint) does not exist."""

    def __str__(self) -> str:  # KeyError quotes its message; we want it plain.
        return str(self.args[0]) if self.args else ""


class MissingDependencyError(DexForceError):
    """An optional dependency is not installed; the message names the pip extra to install."""
