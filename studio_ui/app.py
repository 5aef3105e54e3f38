"""`create_studio_app`: the server's FastAPI app with the studio's viser page beside it.

viser cannot be mounted inside FastAPI, so it runs in the same process on its own port:
the app's lifespan starts the services (via `server.app.create_app`), then a
`ViserServer` bound to 127.0.0.1 with the origin guard, then the `Studio` on the same
`Services` object the REST routes use; shutdown stops them in reverse order. The live
session gets a `TaskLiveAdapter`. `standalone_studio` starts the same stack without the
HTTP server (tests, benchmarks, the screenshot script).
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator, Callable, Iterator
from contextlib import asynccontextmanager, contextmanager
from pathlib import Path

import viser
from fastapi import FastAPI
from starlette.concurrency import run_in_threadpool

from server.app import create_app
from server.job_kinds import JobKinds
from server.live_task import TaskLiveAdapter
from server.services import Services, build_services
from server.settings import Settings
from studio_ui.origin_guard import install_origin_guard
from studio_ui.studio import Studio, StudioCfg

log = logging.getLogger(__name__)

VISER_HOST = "127.0.0.1"


def start_viser(port: int) -> viser.ViserServer:
    """A viser server on 127.0.0.1:`port` (the next free port if taken) with the origin guard."""
    server = viser.ViserServer(host=VISER_HOST, port=port, verbose=False)
    install_origin_guard(server)
    return server


@contextmanager
def standalone_studio(
    data_dir: Path, *, kinds: JobKinds | None = None, max_workers: int = 1,
    viser_port: int = 0, cfg: StudioCfg | None = None,
) -> Iterator[Studio]:  # fmt: skip
    """Services over `data_dir` (with the task live adapter) and a started studio on a
    loopback viser server; everything is stopped on exit."""
    adapter = TaskLiveAdapter()
    settings = Settings(data_dir=data_dir, max_workers=max_workers)
    services = build_services(settings, kinds=kinds, live_adapter=lambda: adapter)
    services.start()
    server = start_viser(viser_port)
    studio = Studio(server, services, cfg or StudioCfg())
    studio.start()
    try:
        yield studio
    finally:
        studio.stop()
        services.stop()
        server.stop()


def create_studio_app(
    settings: Settings,
    viser_port: int = 8080,
    *,
    cfg: StudioCfg | None = None,
    on_ready: Callable[[FastAPI], None] | None = None,
) -> FastAPI:
    """The API app plus the studio page; `app.state.studio` and `app.state.viser_url` are
    set once the lifespan has started, then `on_ready(app)` is called."""
    adapter = TaskLiveAdapter()
    services = build_services(settings, live_adapter=lambda: adapter)

    @asynccontextmanager
    async def studio_lifespan(app: FastAPI, services: Services) -> AsyncIterator[None]:
        server = await run_in_threadpool(start_viser, viser_port)
        studio = Studio(server, services, cfg or StudioCfg())
        await run_in_threadpool(studio.start)
        app.state.studio = studio
        app.state.viser_url = f"http://{VISER_HOST}:{server.get_port()}"
        if on_ready is not None:
            on_ready(app)
        try:
            yield
        finally:
            await run_in_threadpool(studio.stop)
            await run_in_threadpool(server.stop)

    return create_app(settings, services=services, extra_lifespan=studio_lifespan)
