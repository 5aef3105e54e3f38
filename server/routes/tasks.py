"""GET /api/tasks: the registered tasks."""

from __future__ import annotations

import logging

from fastapi import APIRouter

from server.schemas import TaskOut

log = logging.getLogger(__name__)
router = APIRouter(tags=["tasks"])


@router.get("/tasks", response_model=list[TaskOut])
def tasks() -> list[TaskOut]:
    try:
        from dexforce_core.tasks import list_tasks

        infos = list_tasks()
    except ImportError:  # a broken or absent task suite: no tasks, said loudly in the log
        log.exception("the task registry cannot be loaded")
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
        for t in infos
    ]
