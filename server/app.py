"""`create_app(settings)`: the FastAPI application (no import-time globals).

The lifespan starts the services (salvage partial recordings, job runner, live session)
and stops them on shutdown. `extra_lifespan` lets the studio start its viser UI beside
the API with the same services (`app.state.services`).
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable
from contextlib import AbstractAsyncContextManager, asynccontextmanager

from fastapi import FastAPI
from starlette.concurrency import run_in_threadpool

from dexforce_core.recording.meta import software_version
from server.docs import install_docs
from server.errors import install_error_handlers
from server.routes import health, imports, live, recordings, tasks
from server.routes.jobs import jobs_router
from server.security import SecurityMiddleware
from server.services import Services, build_services
from server.settings import Settings

ExtraLifespan = Callable[[FastAPI, Services], AbstractAsyncContextManager[None]]


def create_app(
    settings: Settings,
    *,
    services: Services | None = None,
    extra_lifespan: ExtraLifespan | None = None,
) -> FastAPI:
    """The API app for `settings`; `services` defaults to `build_services(settings)`."""
    services = services if services is not None else build_services(settings)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        await run_in_threadpool(services.start)
        try:
            if extra_lifespan is None:
                yield
            else:
                async with extra_lifespan(app, services):
                    yield
        finally:
            await run_in_threadpool(services.stop)

    app = FastAPI(
        title="DexForce Studio API",
        version=software_version(),
        description="Recordings, jobs (collect, replay, sweep, train, evaluate, import), "
        "live session.",
        lifespan=lifespan,
        docs_url=None,  # served with local assets by install_docs
        redoc_url=None,
    )
    app.state.services = services
    app.state.settings = settings
    install_error_handlers(app)
    install_docs(app)
    for router in (
        health.router,
        tasks.router,
        recordings.router,
        imports.router,
        jobs_router(services.jobs.kinds),
        live.router,
    ):
        app.include_router(router, prefix="/api")
    app.add_middleware(SecurityMiddleware, settings=settings)
    return app
