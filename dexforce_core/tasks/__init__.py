"""Task suite: registry, environments, one module per task."""

from dexforce_core.tasks.base import OUTCOMES, Outcome, Task, TaskInfo, Waypoint
from dexforce_core.tasks.env import CONTACT_THRESHOLD_N, FRAME_HZ, TaskEnv
from dexforce_core.tasks.registry import get_task, list_tasks, register, task_names

__all__ = [
    "CONTACT_THRESHOLD_N",
    "FRAME_HZ",
    "OUTCOMES",
    "Outcome",
    "Task",
    "TaskEnv",
    "TaskInfo",
    "Waypoint",
    "get_task",
    "list_tasks",
    "register",
    "task_names",
]
