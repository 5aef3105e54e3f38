"""`dexforce serve` as a real uvicorn process on 127.0.0.1: raw HTTP, token, shutdown."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
from server_testlib import TOKEN, make_recording

from dexforce_core.cli import main
from server.cli import register

SERVE = "import sys; from dexforce_core.cli import main; from server.cli import register; sys.exit(main(sys.argv[1:], extra=[register]))"  # noqa: E501


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _raw_get(port: int, target: str, host: str = "127.0.0.1") -> bytes:
    """Send the request line exactly as given (no client-side path normalisation)."""
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        s.sendall(f"GET {target} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n".encode())
        chunks = []
        while chunk := s.recv(65536):
            chunks.append(chunk)
    return b"".join(chunks)


def _wait_healthy(proc: subprocess.Popen, base: str) -> None:
    deadline = time.monotonic() + 60
    while True:
        assert proc.poll() is None, proc.stderr.read()
        try:
            if httpx.get(f"{base}/api/health", timeout=1).status_code == 200:
                return
        except httpx.TransportError:
            pass
        assert time.monotonic() < deadline
        time.sleep(0.2)


def test_serve_refuses_an_open_bind_without_token(capsys, monkeypatch) -> None:
    monkeypatch.delenv("DEXFORCE_TOKEN", raising=False)
    assert main(["serve", "--host", "0.0.0.0"], extra=[register]) == 2
    assert "without a token" in capsys.readouterr().err


def test_real_server_process(data_dir: Path) -> None:
    make_recording(data_dir / "slide_cube" / "demo-1.mcap")
    (data_dir.parent / "secret.txt").write_text("TOP-SECRET")
    port = _free_port()
    args = [
        "serve",
        "--port",
        str(port),
        "--data-dir",
        str(data_dir),
        "--token",
        TOKEN,
        "--workers",
        "1",
    ]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen(
        [sys.executable, "-c", SERVE, *args], env=env, stderr=subprocess.PIPE, text=True
    )
    base = f"http://127.0.0.1:{port}"
    try:
        _wait_healthy(proc, base)
        assert httpx.get(f"{base}/docs").status_code == 200
        assert [r["id"] for r in httpx.get(f"{base}/api/recordings").json()] == ["demo-1"]
        for target in (
            "/api/recordings/../../secret.txt",
            "/api/recordings/slide_cube/../../../secret.txt/file",
            "/api/recordings/slide_cube/..%2f..%2f..%2fsecret.txt/file",
            "/api/recordings/%2e%2e/%2e%2e/file",
            "//etc/passwd",
        ):
            reply = _raw_get(port, target)
            status = int(reply.split(b" ", 2)[1])
            assert status in (400, 404), (target, reply[:200])
            assert b"TOP-SECRET" not in reply and b"root:" not in reply
        assert b" 421 " in _raw_get(port, "/api/health", host="rebind.evil.example")
        assert httpx.delete(f"{base}/api/recordings/slide_cube/demo-1").status_code == 401
        authed = httpx.delete(
            f"{base}/api/recordings/slide_cube/demo-1", headers={"Authorization": f"Bearer {TOKEN}"}
        )
        assert authed.status_code == 204
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
    err = proc.stderr.read()
    # uvicorn shuts down gracefully, then re-raises SIGTERM so the exit status shows it.
    assert proc.returncode in (0, -signal.SIGTERM), err[-2000:]
    assert "Application shutdown complete" in err
