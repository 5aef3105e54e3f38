"""GET /api/tasks: the registered tasks."""

from __future__ import annotations

from fastapi import APIRouter

from server.schemas import TaskOut

router = APIRouter(tags=["tasks"])


@router.get("/tasks", response_model=list[TaskOut])
def tasks() -> list[TaskOut]:
    try:
        from dexforce_core.tasks import list_tasks
    except ImportError:  # the task suite is not installed: no tasks, not an error
        return []
    return [
        TaskOut(
            name=t.name,
            fingers=list(t.fingers),
            description=t.description,
            success=getattr(t, "success", ""),
            partial=getattr(t, "partial", ""),
            variants=list(t.variants),
        )
        for t in list_tasks()
    ]
