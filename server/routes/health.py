"""GET /api/health: the server is up; what it runs."""

from __future__ import annotations

from fastapi import APIRouter

from dexforce_core.recording.meta import software_version
from server.deps import ServicesDep
from server.schemas import Health

router = APIRouter(tags=["health"])


@router.get("/health", response_model=Health)
def health(services: ServicesDep) -> Health:
    return Health(
        version=software_version(),
        jobs_active=services.jobs.active_count(),
        live_available=services.live.available,
    )
