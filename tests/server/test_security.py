"""Security bullets of the server issue: token, Host, traversal, body cap, bad uploads."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from server_testlib import TOKEN, make_recording
from starlette.applications import Starlette
from starlette.routing import WebSocketRoute
from starlette.testclient import TestClient
from starlette.websockets import WebSocket, WebSocketDisconnect

from dexforce_core.errors import ConfigError
from server.security import SecurityMiddleware, host_name
from server.settings import Settings

UPLOAD = "/api/recordings"


# -- settings ------------------------------------------------------------------------


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.5", "example.com", "::"])
def test_non_loopback_bind_needs_a_token(host: str, monkeypatch) -> None:
    monkeypatch.delenv("DEXFORCE_TOKEN", raising=False)
    with pytest.raises(ConfigError, match="without a token"):
        Settings(host=host)
    assert Settings(host=host, token=TOKEN).allowed_hosts >= {"localhost", "127.0.0.1", "::1"}


def test_token_comes_from_the_environment(monkeypatch) -> None:
    monkeypatch.setenv("DEXFORCE_TOKEN", TOKEN)
    assert Settings(host="0.0.0.0").token == TOKEN
    assert TOKEN not in repr(Settings())


def test_host_names_are_parsed_without_ports() -> None:
    assert host_name("[::1]:8000") == "::1"
    assert host_name("LocalHost:80") == "localhost"
    assert host_name("127.0.0.1") == "127.0.0.1"


# -- token ---------------------------------------------------------------------------


def test_state_changing_requests_need_the_token(client_factory, recording: Path) -> None:
    client = client_factory(token=TOKEN)
    url = "/api/recordings/slide_cube/demo-1"
    assert client.get(url).status_code == 200  # reads stay open
    assert client.delete(url).status_code == 401
    assert client.delete(url, headers={"Authorization": "Bearer wrong-token"}).status_code == 401
    assert client.post("/api/jobs", json={}).status_code == 401
    assert client.post(f"{url}/annotate", json={"notes": "x"}).status_code == 401
    assert (
        client.post(
            f"{url}/annotate", json={"notes": "x"}, headers={"X-DexForce-Token": TOKEN}
        ).status_code
        == 200
    )
    assert client.delete(url, headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 204


def test_no_permissive_cors(client) -> None:
    pre = client.options(
        "/api/jobs",
        headers={"Origin": "http://evil.example", "Access-Control-Request-Method": "POST"},
    )
    assert "access-control-allow-origin" not in pre.headers
    got = client.get("/api/health", headers={"Origin": "http://evil.example"})
    assert "access-control-allow-origin" not in got.headers


# -- Host ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "host", ["evil.example", "evil.example:8000", "127.0.0.1.evil.example", ""]
)
def test_foreign_host_headers_are_refused(client, host: str) -> None:
    r = client.get("/api/health", headers={"host": host})
    assert r.status_code in (400, 421)


@pytest.mark.parametrize("host", ["localhost:8000", "127.0.0.1", "[::1]:8000"])
def test_loopback_host_headers_are_accepted(client, host: str) -> None:
    assert client.get("/api/health", headers={"host": host}).status_code == 200


def test_extra_hosts_are_accepted(client_factory) -> None:
    client = client_factory(extra_hosts=("studio.lab",))
    assert client.get("/api/health", headers={"host": "studio.lab:8000"}).status_code == 200


def test_host_check_covers_the_event_stream(client_factory) -> None:
    client = client_factory(test_kinds=True)
    job = client.post("/api/jobs", json={"kind": "sleep", "params": {"steps": 1, "dt": 0}}).json()
    r = client.get(f"/api/jobs/{job['id']}/events", headers={"host": "evil.example"})
    assert r.status_code == 421
    with client.stream("GET", f"/api/jobs/{job['id']}/events") as ok:
        assert ok.status_code == 200


def _ws_app(settings: Settings) -> TestClient:
    async def echo(ws: WebSocket) -> None:
        await ws.accept()
        await ws.send_text("hello")
        await ws.close()

    app = SecurityMiddleware(Starlette(routes=[WebSocketRoute("/ws", echo)]), settings)
    return TestClient(app, base_url="http://127.0.0.1")


def test_websockets_get_the_host_and_token_checks() -> None:
    client = _ws_app(Settings(token=TOKEN))
    local = {"host": "127.0.0.1:8000"}  # websocket_connect would send "testserver"
    with client.websocket_connect("/ws", headers={**local, "X-DexForce-Token": TOKEN}) as ws:
        assert ws.receive_text() == "hello"
    for headers in (local, {"host": "evil.example", "X-DexForce-Token": TOKEN}):
        with (
            pytest.raises(WebSocketDisconnect) as refused,
            client.websocket_connect("/ws", headers=headers),
        ):
            pass
        assert refused.value.code == 1008


# -- traversal -----------------------------------------------------------------------

TRAVERSAL = [
    "/api/recordings/..%2F..%2Fetc/passwd/file",
    "/api/recordings/slide_cube/..%2F..%2F..%2Fetc%2Fpasswd/file",
    "/api/recordings/%2Fetc/passwd/file",
    "/api/recordings/slide_cube/%2Fetc%2Fpasswd/file",
    "/api/recordings/slide_cube/%2e%2e/file",
    "/api/recordings/%2e%2e/%2e%2e/file",
    "/api/recordings/slide_cube/..%5C..%5Csecret/file",
    "/api/recordings/slide_cube/demo-1%00.txt/file",
    "/api/recordings/slide_cube/C:%5Cwindows/file",
    "/api/recordings/..%252F..%252Fsecret/x/file",
    "/api/recordings/slide_cube/outside/file",
    "/api/recordings/escape/demo/file",
    "/api/recordings/slide_cube/..%2F..%2Fsecret/frames",
]


@pytest.mark.parametrize("url", TRAVERSAL)
def test_traversal_payloads_never_return_a_file(
    client, recording: Path, data_dir: Path, url: str
) -> None:
    secret = data_dir.parent / "secret.mcap"
    secret.write_bytes(b"TOP-SECRET")
    (data_dir / "slide_cube" / "outside.mcap").symlink_to(secret)
    (data_dir / "escape").symlink_to(data_dir.parent, target_is_directory=True)
    (data_dir.parent / "demo.mcap").write_bytes(b"TOP-SECRET")
    r = client.get(url)
    assert r.status_code in (400, 404), (url, r.status_code)
    assert b"TOP-SECRET" not in r.content and b"root:" not in r.content
    assert client.delete(url.removesuffix("/file").removesuffix("/frames")).status_code in (
        400,
        404,
        405,
    )
    assert secret.exists()


def test_symlinked_files_outside_are_not_listed(client, recording: Path, data_dir: Path) -> None:
    outside = make_recording(data_dir.parent / "elsewhere" / "x.mcap")
    (data_dir / "slide_cube" / "link.mcap").symlink_to(outside)
    assert [r["id"] for r in client.get("/api/recordings").json()] == ["demo-1"]


# -- uploads -------------------------------------------------------------------------


def _tmp_left(data_dir: Path) -> list[str]:
    tmp = data_dir / ".tmp"
    return os.listdir(tmp) if tmp.exists() else []


def test_oversized_upload_gets_413_and_leaves_nothing(
    client_factory, data_dir: Path, tmp_path: Path
) -> None:
    client = client_factory(max_upload_bytes=4096)
    big = make_recording(tmp_path / "big.mcap", n=300).read_bytes()
    assert len(big) > 4096
    declared = client.post(UPLOAD, content=big)
    assert declared.status_code == 413

    def chunks():  # no Content-Length: the cap must hold while streaming
        for i in range(0, len(big), 1000):
            yield big[i : i + 1000]

    streamed = client.post(UPLOAD, content=chunks())
    assert streamed.status_code == 413, streamed.text
    multipart = client.post(UPLOAD, files={"file": ("big.mcap", big)})
    assert multipart.status_code == 413
    assert _tmp_left(data_dir) == [] and client.get("/api/recordings").json() == []


@pytest.mark.parametrize("corruption", ["garbage", "empty", "truncated", "flipped", "no_file_part"])
def test_corrupt_uploads_get_422_and_leave_nothing(
    client, data_dir: Path, tmp_path: Path, corruption: str
) -> None:
    good = make_recording(tmp_path / "good.mcap").read_bytes()
    flipped = bytearray(good)
    flipped[len(good) // 2] ^= 0xFF
    body = {
        "garbage": os.urandom(5000),
        "empty": b"",
        "truncated": good[: len(good) // 2],
        "flipped": bytes(flipped),
    }.get(corruption)
    if body is None:
        r = client.post(UPLOAD, files={"other": ("x.mcap", good)})
    else:
        r = client.post(UPLOAD, content=body)
    assert r.status_code == 422, r.text
    assert r.json()["detail"]
    assert _tmp_left(data_dir) == [] and client.get("/api/recordings").json() == []


def test_upload_with_a_path_as_id_is_refused(client, tmp_path: Path) -> None:
    good = make_recording(tmp_path / "good.mcap").read_bytes()
    for bad in ("../../x", "/etc/passwd", "a/b", "..", "x" * 65):
        assert client.post(UPLOAD, params={"id": bad}, content=good).status_code == 422, bad
    hostile_name = client.post(UPLOAD, files={"file": ("../../../etc/evil.mcap", good)})
    assert hostile_name.status_code == 201 and hostile_name.json()["id"] == "evil"
