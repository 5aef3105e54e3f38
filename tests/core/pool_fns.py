"""Functions the pool tests run in pool workers (imported by name there)."""

from __future__ import annotations

import os
import uuid

from dexforce_core.errors import ConfigError


def make_state(offset: int) -> dict:
    """A worker's state: an offset, and an id that tells which initialiser call built it."""
    return {"offset": offset, "init_id": uuid.uuid4().hex, "pid": os.getpid()}


def failing_init(offset: int) -> dict:
    raise ConfigError(f"cannot build the state for offset {offset}")


def square_plus(state: dict, x: int) -> dict:
    """x^2 + offset, and where it ran."""
    return {"value": x * x + state["offset"], "init_id": state["init_id"], "pid": os.getpid()}


def bad_item(state: dict, x: int) -> int:
    if x == 3:
        raise ConfigError("item 3 is not allowed; allowed: any other")
    return x


def crash_on(state: dict, x: int) -> int:
    if x == 1:
        os._exit(7)
    return x
