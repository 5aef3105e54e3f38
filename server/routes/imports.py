"""POST /api/recordings/import: a real-robot ROS 2 bag (and its map) -> an `import` job.

The body is streamed into a staged file (`server.imports`, under the data dir's `.tmp`)
as the recording upload is; the job then reads it and deletes it. Bad parameters or a
bad map get 422 at once, and the upload is discarded.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool

from dexforce_core.interop.ros2_map import map_from_json
from dexforce_core.kinds import ImportStage, Ros2Preset
from server.deps import JobsDep, StoreDep
from server.imports import staged_import
from server.paths import NAME_PATTERN
from server.schemas import JobOut
from server.uploads import BodyDecoder

router = APIRouter(prefix="/recordings", tags=["recordings"])

NameQuery = Annotated[str | None, Query(pattern=NAME_PATTERN)]
IMPORT_DOC = {
    "requestBody": {
        "required": True,
        "description": "multipart: `file`, the ROS 2 .mcap, and optionally `map`, the map "
        "as JSON text (or the `preset` query, or both: the map then overrides the preset)",
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["file"],
                    "properties": {
                        "file": {"type": "string", "format": "binary"},
                        "map": {"type": "string", "description": "the map, JSON"},
                    },
                }
            }
        },
    }
}


@router.post("/import", response_model=JobOut, status_code=202, openapi_extra=IMPORT_DOC)
async def import_ros2(
    request: Request,
    store: StoreDep,
    jobs: JobsDep,
    preset: Ros2Preset | None = None,
    task: NameQuery = None,
    variant: Annotated[str, Query(pattern=NAME_PATTERN)] = "default",
    stage: ImportStage = "kinesthetic",
    source_id: NameQuery = None,
) -> JobOut:
    """Upload a real-robot ROS 2 MCAP: an `import` job makes the recording (follow it at
    /api/jobs/{id}; its result names the recording)."""
    with staged_import(store.data_dir) as staged:
        decoder = BodyDecoder(request.headers.get("content-type"), staged.file, fields=("map",))
        async for chunk in request.stream():
            decoder.feed(chunk)
        decoder.finish()
        options = {
            "map": json_map(decoder.fields.get("map")),
            "preset": preset,
            "task": task,
            "variant": variant,
            "stage": stage,
            "source_id": source_id,
        }
        job = await run_in_threadpool(staged.submit, jobs, decoder.filename, **options)
    return JobOut.from_record(job)


def json_map(text: str | None) -> dict | None:
    """A map sent as JSON text, None when empty (ConfigError when it is not an object)."""
    return map_from_json(text) if text is not None and text.strip() else None
