"""/api/jobs: submit, list, inspect, cancel, and follow a job's progress (SSE).

The body of `POST /api/jobs` is `{"kind": ..., "params": {...}}`, a union discriminated
by `kind` over the registered job kinds, so /docs shows each kind's typed parameters
and bad parameters get 422 before anything runs. The router is built per app from the
runner's kind registry (`jobs_router(kinds)`).
"""

import asyncio
from collections.abc import AsyncIterator
from typing import Annotated, Literal, Union

from fastapi import APIRouter, Body, Query
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, ConfigDict, Field, create_model

from server.deps import JobsDep
from server.job_kinds import JobKinds
from server.jobdb import JobState
from server.jobs import JobRunner
from server.paths import NAME_PATTERN
from server.schemas import JobKindOut, JobOut

POLL_S = 0.1
HEARTBEAT_S = 15.0


def request_model(kinds: JobKinds) -> object:
    """The discriminated union of `{kind: Literal[name], params: <kind's model>}`."""
    models = [
        create_model(
            f"{k.name.title().replace('_', '')}JobIn",
            __config__=ConfigDict(extra="forbid"),
            kind=(Literal[k.name], ...),  # type: ignore[arg-type]
            params=(k.params, Field(default_factory=k.params))
            if _all_defaults(k.params)
            else (k.params, ...),
        )
        for k in kinds
    ]
    if len(models) == 1:
        return models[0]
    return Annotated[Union[tuple(models)], Field(discriminator="kind")]  # noqa: UP007


def _all_defaults(model: type[BaseModel]) -> bool:
    return all(not f.is_required() for f in model.model_fields.values())


def jobs_router(kinds: JobKinds) -> APIRouter:
    router = APIRouter(prefix="/jobs", tags=["jobs"])
    JobIn = request_model(kinds)

    @router.post("", response_model=JobOut, status_code=202)
    def submit_job(body: Annotated[JobIn, Body()], jobs: JobsDep) -> JobOut:  # type: ignore[valid-type]
        """Validate and queue a job; returns at once with its id (poll or follow /events)."""
        # JobIn is built at run time, so mypy cannot see its fields.
        return JobOut.from_record(jobs.submit(body.kind, body.params))  # type: ignore[attr-defined]

    @router.get("", response_model=list[JobOut])
    def list_jobs(
        jobs: JobsDep,
        state: Annotated[JobState | None, Query()] = None,
        kind: Annotated[str | None, Query(pattern=NAME_PATTERN)] = None,
        limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    ) -> list[JobOut]:
        return [JobOut.from_record(j) for j in jobs.list(state=state, kind=kind, limit=limit)]

    @router.get("/kinds", response_model=list[JobKindOut])
    def job_kinds() -> list[JobKindOut]:
        return [
            JobKindOut(
                name=k.name, description=k.description, params_schema=k.params.model_json_schema()
            )
            for k in kinds
        ]

    @router.get("/{job_id}", response_model=JobOut)
    def get_job(job_id: str, jobs: JobsDep) -> JobOut:
        return JobOut.from_record(jobs.get(job_id))

    @router.post("/{job_id}/cancel", response_model=JobOut)
    def cancel_job(job_id: str, jobs: JobsDep) -> JobOut:
        """Stop a queued or running job (409 if it already ended)."""
        return JobOut.from_record(jobs.cancel(job_id))

    @router.get("/{job_id}/events", response_class=StreamingResponse)
    def job_events(job_id: str, jobs: JobsDep) -> StreamingResponse:
        """Server-sent events: `progress` with the job on every change, then `done`."""
        jobs.get(job_id)  # 404 before the stream starts
        return StreamingResponse(
            _events(jobs, job_id),
            media_type="text/event-stream",
            headers={"Cache-Control": "no-cache"},
        )

    return router


async def _events(jobs: JobRunner, job_id: str) -> AsyncIterator[str]:
    last = None
    quiet = 0.0
    while True:
        job = await asyncio.to_thread(jobs.get, job_id)
        seen = (job.state, job.progress, job.message)
        if seen != last:
            data = JobOut.from_record(job).model_dump_json()
            yield f"event: {'done' if job.done else 'progress'}\ndata: {data}\n\n"
            last, quiet = seen, 0.0
        elif quiet >= HEARTBEAT_S:
            yield ": keep-alive\n\n"
            quiet = 0.0
        if job.done:
            return
        await asyncio.sleep(POLL_S)
        quiet += POLL_S
