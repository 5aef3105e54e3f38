"""`dexforce studio`: the API and the studio page start in one process, on loopback."""

from __future__ import annotations

import argparse

from fastapi.testclient import TestClient
from viser_probe import ViserProbe

from server.settings import Settings
from studio_ui.app import create_studio_app
from studio_ui.cli import register


def test_studio_command_arguments():
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(
        ["studio", "--port", "8001", "--viser-port", "8081", "--data-dir", "d"]
    )
    assert (args.host, args.port, args.viser_port, args.data_dir) == ("127.0.0.1", 8001, 8081, "d")
    assert args.func.__module__ == "studio_ui.cli"


def test_app_lifespan_serves_api_and_page_with_shared_services(tmp_path):
    ready = []
    app = create_studio_app(
        Settings(data_dir=tmp_path, max_workers=1, token=None), viser_port=0, on_ready=ready.append
    )
    with TestClient(app, base_url="http://127.0.0.1") as client:
        assert ready == [app]
        url = app.state.viser_url
        assert url.startswith("http://127.0.0.1:")
        assert client.get("/api/health").status_code == 200
        studio = app.state.studio
        assert studio.services is app.state.services  # the page and the routes share them
        assert (
            client.post("/api/live/reset", json={"task": "slide_cube", "seed": 0}).status_code
            == 200
        )
        with ViserProbe(url.replace("http", "ws")) as page:
            assert page.closed is None
        assert studio.services.live.snapshot().task == "slide_cube"
    assert studio.loop._thread is None  # stopped with the app
