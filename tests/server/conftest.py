"""Fixtures for the server tests: real recordings in tmp_path, settings, a TestClient."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:  # spawned job workers import the test job functions by name
    sys.path.insert(0, str(HERE))

from server_testlib import make_recording  # noqa: E402


@pytest.fixture
def data_dir(tmp_path: Path) -> Path:
    d = tmp_path / "data"
    d.mkdir()
    return d


@pytest.fixture
def recording(data_dir: Path) -> Path:
    return make_recording(data_dir / "slide_cube" / "demo-1.mcap")


@pytest.fixture
def client_factory(data_dir: Path) -> Iterator:
    """Make started TestClients of `create_app(Settings(...))` (the lifespan runs inside).

    `test_kinds=True` adds the job kinds of `server_test_jobs`; `live_adapter` is a
    factory for the live session's adapter.
    """
    from server_test_jobs import TEST_KINDS

    from server.app import create_app
    from server.job_kinds import default_kinds
    from server.services import build_services
    from server.settings import Settings

    clients: list[TestClient] = []

    def make(test_kinds: bool = False, live_adapter=None, **settings_kwargs) -> TestClient:
        settings_kwargs.setdefault("data_dir", data_dir)
        settings_kwargs.setdefault("max_workers", 2)
        settings_kwargs.setdefault("token", None)
        settings = Settings(**settings_kwargs)
        kinds = default_kinds()
        for kind in TEST_KINDS if test_kinds else ():
            kinds.register(kind)
        services = build_services(settings, kinds=kinds, live_adapter=live_adapter)
        client = TestClient(create_app(settings, services=services), base_url="http://127.0.0.1")
        client.__enter__()
        clients.append(client)
        return client

    yield make
    for c in clients:
        c.__exit__(None, None, None)


@pytest.fixture
def client(client_factory) -> TestClient:
    return client_factory()
