"""`RecordingMeta`: what a recording is (task, stage, gains, outcome), stored as MCAP metadata.

The metadata record is named `dexforce`; MCAP metadata values are strings, so string
fields are stored as-is and every other field as JSON. A finished recording holds exactly
one `dexforce` record, written at `finish` with the outcome label, so any MCAP reader that
looks the name up gets the final metadata. The writer also stores the metadata as it was
at the start, under `dexforce.partial`: only `salvage` reads that one (a killed writer
never reached `finish`). Files written before this rule may hold two `dexforce` records;
the project's reader takes the last one, which is the final one.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields
from functools import cache
from importlib import metadata as _pkg_metadata

from dexforce_core.constants import FRAME_HZ, K_P_DEFAULT, K_V_DEFAULT, PHYSICS_TIMESTEP_S
from dexforce_core.errors import ConfigError
from dexforce_core.kinds import FINGERS, OUTCOMES, STAGES, OutcomeLabel, Stage
from dexforce_core.validate import choice, finite_float

METADATA_NAME = "dexforce"
PARTIAL_METADATA_NAME = "dexforce.partial"
"""The start-of-recording copy of the metadata, for `salvage` only (no outcome yet)."""
FORMAT_VERSION = "1"
_STRING_FIELDS = frozenset(
    {"task", "stage", "source_id", "success", "outcome_reason", "software_version"}
)


@cache
def software_version() -> str:
    """Version of the installed DexForce Studio package, "0.1.0" when not installed."""
    try:
        return _pkg_metadata.version("dexforce-studio")
    except _pkg_metadata.PackageNotFoundError:
        return "0.1.0"


@dataclass(frozen=True)
class RecordingMeta:
    """Description of one recording; validated on construction (ConfigError).

    Attributes:
        task: task name from the task registry.
        seed: initial-configuration seed.
        stage: one of `kinds.STAGES`.
        fingers: recorded fingers in array order, a subset of `kinds.FINGERS`.
        rate_hz: frame rate of the recording (Hz).
        timestep: physics timestep (s).
        k_p, k_v: impedance gains (N/m, N s/m).
        k_f: force-informed target gain (m/N) that made `/hand/targets`, if any.
        source_id: recording id this one derives from (a replay's demo), if any.
        success: outcome label, one of `kinds.OUTCOMES`, or None (not labelled yet).
        outcome_reason: why the outcome was given.
        software_version: version of DexForce Studio that wrote the file.
        extra: JSON-serialisable extras (target kind, task variant, notes, trim...).
    """

    task: str
    seed: int
    stage: Stage
    fingers: tuple[str, ...]
    rate_hz: float = FRAME_HZ
    timestep: float = PHYSICS_TIMESTEP_S
    k_p: float = K_P_DEFAULT
    k_v: float = K_V_DEFAULT
    k_f: float | None = None
    source_id: str | None = None
    success: OutcomeLabel | None = None
    outcome_reason: str | None = None
    software_version: str = field(default_factory=software_version)
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.task, str) or not self.task:
            raise ConfigError(f"task must be a non-empty string, got {self.task!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ConfigError(f"seed must be an integer, got {self.seed!r}")
        choice("stage", self.stage, STAGES)
        object.__setattr__(self, "fingers", _check_fingers(self.fingers))
        finite_float("rate_hz", self.rate_hz, lo=1e-6)
        finite_float("timestep", self.timestep, lo=1e-9)
        finite_float("k_p", self.k_p, lo=0.0)
        finite_float("k_v", self.k_v, lo=0.0)
        if self.k_f is not None:
            finite_float("k_f", self.k_f, lo=0.0)
        if self.success is not None:
            choice("success label", self.success, OUTCOMES)
        for name in ("source_id", "outcome_reason", "software_version"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, str):
                raise ConfigError(f"{name} must be a string or None, got {value!r}")
        if not isinstance(self.extra, dict):
            raise ConfigError(f"extra must be a dict, got {type(self.extra).__name__}")
        try:
            json.dumps(self.extra, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"extra must be JSON-serialisable (finite numbers): {exc}") from None

    def to_record(self) -> dict[str, str]:
        """The MCAP metadata key/values: strings as-is, everything else JSON; None omitted."""
        out: dict[str, str] = {"format_version": FORMAT_VERSION}
        for key, value in asdict(self).items():
            if value is None:
                continue
            out[key] = value if isinstance(value, str) else json.dumps(value)
        return out

    @classmethod
    def from_record(cls, record: dict[str, str]) -> RecordingMeta:
        """Inverse of `to_record`; unknown keys are ignored. Raises ConfigError if invalid."""
        kwargs: dict[str, object] = {}
        for f in fields(cls):
            if f.name not in record:
                continue
            raw = record[f.name]
            kwargs[f.name] = raw if f.name in _STRING_FIELDS else _json_value(f.name, raw)
        missing = [n for n in ("task", "seed", "stage", "fingers") if n not in kwargs]
        if missing:
            raise ConfigError(f"metadata record lacks {', '.join(missing)}")
        return cls(**kwargs)  # type: ignore[arg-type]


def metadata_record(meta: RecordingMeta, joint_names: Sequence[str]) -> dict[str, str]:
    """The `dexforce` metadata record: the meta's fields plus the joint names (JSON list)."""
    return {**meta.to_record(), "joint_names": json.dumps(list(joint_names))}


def _json_value(name: str, raw: str) -> object:
    try:
        return json.loads(raw)
    except ValueError:
        raise ConfigError(f"metadata {name}={raw!r} is not valid JSON") from None


def _check_fingers(fingers: object) -> tuple[str, ...]:
    if isinstance(fingers, str) or not isinstance(fingers, tuple | list):
        raise ConfigError(f"fingers must be a tuple of names, got {fingers!r}")
    out = tuple(fingers)
    if not out:
        raise ConfigError(f"at least one finger is needed; allowed: {', '.join(FINGERS)}")
    for name in out:
        if not isinstance(name, str):
            raise ConfigError(f"finger names must be strings, got {name!r}")
        choice("finger", name, FINGERS)
    if len(set(out)) != len(out):
        raise ConfigError(f"fingers must be unique, got {out}")
    return out
