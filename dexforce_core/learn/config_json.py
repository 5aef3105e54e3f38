"""JSON round trip and field checks for the learning configs (frozen dataclasses).

Configs are stored in `config.json` next to each checkpoint; JSON has no tuples, so
`from_json_dict` turns lists back into tuples to keep configs hashable and equal to
the originals.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

from dexforce_core.errors import ConfigError

T = TypeVar("T")


def to_json_dict(cfg: object) -> dict[str, Any]:
    """Return the dataclass `cfg` as a JSON-serialisable dict (tuples become lists)."""
    return dataclasses.asdict(cfg)  # type: ignore[call-overload]


def from_json_dict(cls: type[T], data: dict[str, Any]) -> T:
    """Build `cls` from a dict written by `to_json_dict`; unknown keys raise ConfigError."""
    if not isinstance(data, dict):
        raise ConfigError(f"{cls.__name__} must be a JSON object, got {type(data).__name__}")
    names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ConfigError(
            f"unknown {cls.__name__} field(s) {', '.join(unknown)}; allowed: {', '.join(names)}"
        )
    return cls(**{k: _tuples(v) for k, v in data.items()})


def _tuples(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value
