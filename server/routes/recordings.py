"""/api/recordings: list, metadata (a replay's with its force fidelity), download, upload,
delete, annotate, frames, targets.

Recordings are named by `{task}/{id}`; a name that is not an id is simply not found
(404), so traversal payloads never reach the file system (see `server.paths`).
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, JSONResponse, Response

from dexforce_core.constants import K_F_DEFAULT
from dexforce_core.control import K_F_RANGE
from dexforce_core.kinds import Stage
from dexforce_core.recording import Annotation
from dexforce_core.recording.catalog import LabelFilter
from server.deps import StoreDep
from server.paths import NAME_PATTERN
from server.schemas import (
    AnnotateIn,
    EventOut,
    FidelityOut,
    FramesOut,
    RecordingDetail,
    RecordingMetaOut,
    RecordingOut,
    TargetsOut,
)
from server.store import MAX_POINTS
from server.uploads import BodyDecoder

router = APIRouter(prefix="/recordings", tags=["recordings"])

NameQuery = Annotated[str | None, Query(pattern=NAME_PATTERN)]
Time = Annotated[float | None, Query(ge=0, le=1e6, allow_inf_nan=False, description="s")]
MaxPoints = Annotated[int, Query(ge=1, le=MAX_POINTS)]
Decimals = Annotated[
    int, Query(ge=0, le=15, description="round numbers to this many decimals (6: um, uN)")
]
UPLOAD_DOC = {
    "requestBody": {
        "required": True,
        "description": "the MCAP file, raw or as the multipart field `file`",
        "content": {
            "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["file"],
                    "properties": {"file": {"type": "string", "format": "binary"}},
                }
            },
        },
    }
}


@router.get("", response_model=list[RecordingOut])
def list_recordings(
    store: StoreDep,
    task: NameQuery = None,
    stage: Stage | None = None,
    label: LabelFilter | None = None,
) -> list[RecordingOut]:
    return [RecordingOut.from_info(i) for i in store.list(task=task, stage=stage, label=label)]


@router.post("", response_model=RecordingOut, status_code=201, openapi_extra=UPLOAD_DOC)
async def upload_recording(request: Request, store: StoreDep, id: NameQuery = None) -> RecordingOut:
    """Store an uploaded recording after validating it (422 with the reason if invalid)."""
    with store.upload() as up:
        decoder = BodyDecoder(request.headers.get("content-type"), up.file)
        async for chunk in request.stream():
            decoder.feed(chunk)
        decoder.finish()
        info = await run_in_threadpool(up.commit, id, decoder.filename)
    return RecordingOut.from_info(info)


@router.get("/{task}/{rec_id}", response_model=RecordingDetail)
def get_recording(task: str, rec_id: str, store: StoreDep) -> RecordingDetail:
    info = store.info(task, rec_id)
    events = store.reader(task, rec_id).events()
    meta = RecordingMetaOut.model_validate(info.meta, from_attributes=True)
    fidelity = store.fidelity(task, rec_id)
    return RecordingDetail(
        **RecordingOut.from_info(info).model_dump(),
        meta=meta,
        events=[EventOut.model_validate(e, from_attributes=True) for e in events],
        fidelity=None if fidelity is None else FidelityOut.from_report(fidelity),
    )


@router.get("/{task}/{rec_id}/file", response_class=FileResponse)
def download_recording(task: str, rec_id: str, store: StoreDep) -> FileResponse:
    path = store.path(task, rec_id)
    return FileResponse(path, media_type="application/octet-stream", filename=path.name)


@router.delete("/{task}/{rec_id}", status_code=204, response_class=Response)
def delete_recording(task: str, rec_id: str, store: StoreDep) -> Response:
    store.delete(task, rec_id)
    return Response(status_code=204)


@router.post("/{task}/{rec_id}/annotate", response_model=RecordingOut)
def annotate_recording(task: str, rec_id: str, body: AnnotateIn, store: StoreDep) -> RecordingOut:
    events = [Annotation(e.t0, e.t1, e.label, e.notes) for e in body.events]
    info = store.annotate(
        task, rec_id, success=body.success, notes=body.notes, trim=body.trim, events=events
    )
    return RecordingOut.from_info(info)


@router.get("/{task}/{rec_id}/frames", response_model=FramesOut)
def frames(
    task: str,
    rec_id: str,
    store: StoreDep,
    t0: Time = None,
    t1: Time = None,
    max_points: MaxPoints = 1000,
    decimals: Decimals = 6,
) -> JSONResponse:
    """Per-frame arrays in [t0, t1] s, evenly decimated to at most `max_points`."""
    return _arrays_response(store.frames(task, rec_id, t0, t1, max_points), decimals)


@router.get("/{task}/{rec_id}/targets", response_model=TargetsOut)
def targets(
    task: str,
    rec_id: str,
    store: StoreDep,
    k_f: Annotated[
        float, Query(ge=K_F_RANGE[0], le=K_F_RANGE[1], allow_inf_nan=False, description="m/N")
    ] = K_F_DEFAULT,
    t0: Time = None,
    t1: Time = None,
    max_points: MaxPoints = 1000,
    decimals: Decimals = 6,
) -> JSONResponse:
    """Force-informed targets x_f = x_o + k_f f for any k_f in [0, 0.05] m/N."""
    return _arrays_response(store.targets(task, rec_id, k_f, t0, t1, max_points), decimals)


def _arrays_response(data: dict, decimals: int) -> JSONResponse:
    # Built directly (response_model is for the docs): validating ~10^4 floats through
    # pydantic would dominate the latency. Rounding halves the size and the encoding
    # time (JSON spends its time writing 17-digit floats); the file keeps exact values.
    body = {}
    for key, value in data.items():
        if isinstance(value, np.ndarray):
            value = (value.round(decimals) if value.dtype.kind == "f" else value).tolist()
        body[key] = value
    return JSONResponse(body)
