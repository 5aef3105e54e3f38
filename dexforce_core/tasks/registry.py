"""The task registry: name -> Task instance."""

from __future__ import annotations

import importlib

from dexforce_core.errors import NotFoundError
from dexforce_core.tasks.base import Task, TaskInfo

_TASKS: dict[str, Task] = {}


def register(cls: type[Task]) -> type[Task]:
    """Class decorator: instantiate and register a task under `cls.info.name`."""
    _TASKS[cls.info.name] = cls()
    return cls


def get_task(name: str) -> Task:
    """The registered task `name`; NotFoundError lists the known ones."""
    _load_builtin()
    try:
        return _TASKS[name]
    except KeyError:
        raise NotFoundError(
            f"unknown task {name!r}; known tasks: {', '.join(sorted(_TASKS))}"
        ) from None


def list_tasks() -> list[TaskInfo]:
    _load_builtin()
    return [t.info for _, t in sorted(_TASKS.items())]


def task_names() -> tuple[str, ...]:
    _load_builtin()
    return tuple(sorted(_TASKS))


# Task modules; importing one registers its task.
BUILTIN = (
    "dexforce_core.tasks.slide_cube",
    "dexforce_core.tasks.reorient_smiley",
    "dexforce_core.tasks.flip_box",
    "dexforce_core.tasks.open_airpods",
    "dexforce_core.tasks.grasp_battery",
    "dexforce_core.tasks.unscrew_nut",
)


def _load_builtin() -> None:
    for name in BUILTIN:
        importlib.import_module(name)
