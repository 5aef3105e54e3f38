"""Task suite: registry, environments, scripted operators, one module per task."""

from dexforce_core.tasks.base import Outcome, Task, TaskInfo, Waypoint
from dexforce_core.tasks.env import TaskEnv
from dexforce_core.tasks.registry import get_task, list_tasks, register, task_names
from dexforce_core.tasks.script import OperatorScript, script_rng, smooth_path

__all__ = [
    "OperatorScript",
    "Outcome",
    "Task",
    "TaskEnv",
    "TaskInfo",
    "Waypoint",
    "get_task",
    "list_tasks",
    "register",
    "script_rng",
    "smooth_path",
    "task_names",
]
