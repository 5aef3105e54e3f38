"""`Annotated` dependency aliases: routes declare what they use, tests can override it."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from server.jobs import JobRunner
from server.live import LiveSession
from server.services import Services
from server.store import RecordingStore


def get_services(request: Request) -> Services:
    return request.app.state.services


def get_store(request: Request) -> RecordingStore:
    return get_services(request).store


def get_jobs(request: Request) -> JobRunner:
    return get_services(request).jobs


def get_live(request: Request) -> LiveSession:
    return get_services(request).live


ServicesDep = Annotated[Services, Depends(get_services)]
StoreDep = Annotated[RecordingStore, Depends(get_store)]
JobsDep = Annotated[JobRunner, Depends(get_jobs)]
LiveDep = Annotated[LiveSession, Depends(get_live)]
