"""Input checks shared by the library: finite numbers, ranges, shapes, names."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from dexforce_core.errors import ConfigError


def finite_float(
    name: str, value: object, *, lo: float | None = None, hi: float | None = None
) -> float:
    """Return `value` as a float, or raise ConfigError naming it and the allowed range."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    allowed = _range_text(lo, hi)
    if not math.isfinite(x):
        raise ConfigError(f"{name} must be finite, got {x}; allowed: {allowed}")
    if (lo is not None and x < lo) or (hi is not None and x > hi):
        raise ConfigError(f"{name}={x} is out of range; allowed: {allowed}")
    return x


def _range_text(lo: float | None, hi: float | None) -> str:
    if lo is not None and hi is not None:
        return f"[{lo}, {hi}]"
    if lo is not None:
        return f">= {lo}"
    if hi is not None:
        return f"<= {hi}"
    return "any finite number"


def finite_array(name: str, value: object, shape: Sequence[int | None]) -> np.ndarray:
    """Return `value` as a float64 array of `shape` (None = any size), all finite."""
    arr = np.asarray(value, dtype=np.float64)
    want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
    if arr.ndim != len(shape) or any(
        s is not None and a != s for a, s in zip(arr.shape, shape, strict=True)
    ):
        raise ConfigError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be finite everywhere; found NaN or Inf")
    return arr


def choice(name: str, value: str, allowed: Iterable[str]) -> str:
    """Return `value` if it is one of `allowed`, else raise ConfigError listing them."""
    allowed = tuple(allowed)
    if value not in allowed:
        raise ConfigError(f"unknown {name} {value!r}; allowed: {', '.join(allowed)}")
    return value


def check_int(name: str, value: object, *, lo: int | None = None, hi: int | None = None) -> int:
    """Return `value` if it is an int within [lo, hi], else raise ConfigError naming it.

    `True` and `False` are refused: a bool is an int to Python, never a count or a seed."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name} must be an integer, got {value!r}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        bounds = " and ".join(
            text for text, b in ((f">= {lo}", lo), (f"<= {hi}", hi)) if b is not None
        )
        raise ConfigError(f"{name}={value} is out of range; allowed: {bounds}")
    return value
