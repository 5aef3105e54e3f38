"""HTTP status of every error we raise on purpose, and handlers that render them.

ConfigError and RecordingError -> 422 (the input is wrong), NotFoundError -> 404,
StorageError -> 507 (the disk is full or failing; nothing stored was harmed), any other
DexForceError -> 409 (the request conflicts with the current state: a finished job, an
existing recording, no live session). Request validation errors are rendered
without echoing the input, which may hold NaN and break JSON encoding.
"""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from dexforce_core.errors import (
    ConfigError,
    DexForceError,
    NotFoundError,
    RecordingError,
    StorageError,
)

log = logging.getLogger(__name__)

_STATUS: tuple[tuple[type[DexForceError], int], ...] = (
    (NotFoundError, 404),
    (ConfigError, 422),
    (RecordingError, 422),
    (StorageError, 507),
    (DexForceError, 409),
)


def status_of(exc: DexForceError) -> int:
    return next(code for cls, code in _STATUS if isinstance(exc, cls))


async def _dexforce_error(request: Request, exc: Exception) -> JSONResponse:
    code = status_of(exc)  # type: ignore[arg-type]
    log.info("%s %s -> %d: %s", request.method, request.url.path, code, exc)
    return JSONResponse({"detail": str(exc)}, status_code=code)


async def _validation_error(request: Request, exc: Exception) -> JSONResponse:
    errors = [
        {"type": e.get("type"), "loc": list(e.get("loc", ())), "msg": str(e.get("msg"))}
        for e in exc.errors()  # type: ignore[attr-defined]
    ]
    return JSONResponse({"detail": errors}, status_code=422)


def install_error_handlers(app: FastAPI) -> None:
    app.add_exception_handler(DexForceError, _dexforce_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
