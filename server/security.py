"""`SecurityMiddleware`: Host allow-list, token for state changes, request body cap.

Pure ASGI (no BaseHTTPMiddleware) so the same checks cover plain HTTP, streamed
responses (server-sent events) and websockets, and so the body cap is enforced
while the body streams in rather than after it has been buffered.

- Host (DNS rebinding): a request whose Host header is not in
  `Settings.allowed_hosts` gets 421 (400 when it has no Host); a websocket is
  closed before the handshake completes (the client sees 403).
- Token: with `Settings.token` set, POST/PUT/PATCH/DELETE and every websocket need
  `Authorization: Bearer <token>` or `X-DexForce-Token: <token>` (401 otherwise).
  Reads stay open so that loopback tools and the docs page work unchanged.
- Body cap: a declared Content-Length above `max_upload_bytes` gets 413 at once; a
  streamed body is counted chunk by chunk and the read that crosses the cap raises
  `BodyTooLarge` (an HTTPException, so FastAPI's handlers render it as 413).
- No CORS middleware on purpose: browsers then refuse cross-origin reads, and the
  token (a custom header) cannot be sent cross-origin without a preflight we deny.
"""

from __future__ import annotations

import hmac
import json
import logging

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from server.settings import Settings

log = logging.getLogger(__name__)

STATE_CHANGING = frozenset({"POST", "PUT", "PATCH", "DELETE"})
TOKEN_HEADER = b"x-dexforce-token"


class BodyTooLarge(HTTPException):
    """The request body crossed `Settings.max_upload_bytes`."""

    def __init__(self, limit: int) -> None:
        super().__init__(413, f"request body exceeds the limit of {limit} bytes")


def host_name(value: str) -> str:
    """The host part of a Host header, lower-case: `[::1]:8000` -> `::1`, `a:80` -> `a`."""
    value = value.strip().lower()
    if value.startswith("["):
        return value[1 : value.find("]")] if "]" in value else value
    if value.count(":") == 1:
        return value.split(":", 1)[0]
    return value


class SecurityMiddleware:
    """Wraps an ASGI app with the checks described in the module docstring."""

    def __init__(self, app: ASGIApp, settings: Settings) -> None:
        self.app = app
        self.allowed = settings.allowed_hosts
        self.token = settings.token.encode() if settings.token else None
        self.limit = settings.max_upload_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = _headers(scope)
        refusal = self._refusal(scope, headers)
        if refusal is not None:
            status, detail = refusal
            log.warning("refused %s %s: %s", scope["type"], scope.get("path"), detail)
            if scope["type"] == "websocket":
                await send({"type": "websocket.close", "code": 1008, "reason": detail})
            else:
                await _send_json(send, status, detail)
            return
        if scope["type"] == "websocket":
            await self.app(scope, receive, send)
            return
        started = False

        async def tracking_send(message: Message) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, self._capped(receive), tracking_send)
        except BodyTooLarge as exc:
            # Reached only when the app let the error through (FastAPI renders it itself).
            if started:
                raise
            await _send_json(send, 413, exc.detail)

    def _refusal(self, scope: Scope, headers: dict[bytes, bytes]) -> tuple[int, str] | None:
        host = headers.get(b"host")
        if host is None:
            return 400, "missing Host header"
        if host_name(host.decode("latin-1")) not in self.allowed:
            return 421, "Host header not allowed; see Settings.extra_hosts"
        state_changing = scope["type"] == "websocket" or scope.get("method") in STATE_CHANGING
        if self.token is not None and state_changing and not _has_token(headers, self.token):
            return 401, "missing or wrong token (Authorization: Bearer <token>)"
        length = headers.get(b"content-length")
        if length is not None:
            if not length.isdigit():
                return 400, "invalid Content-Length"
            if int(length) > self.limit:
                return 413, f"request body exceeds the limit of {self.limit} bytes"
        return None

    def _capped(self, receive: Receive) -> Receive:
        seen = 0
        limit = self.limit

        async def capped_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    raise BodyTooLarge(limit)
            return message

        return capped_receive


def _has_token(headers: dict[bytes, bytes], token: bytes) -> bool:
    given = headers.get(TOKEN_HEADER)
    auth = headers.get(b"authorization", b"")
    if given is None and auth[:7].lower() == b"bearer ":
        given = auth[7:].strip()
    return given is not None and hmac.compare_digest(given, token)


def _headers(scope: Scope) -> dict[bytes, bytes]:
    # The first value wins for a repeated header; ASGI names are lower-case already.
    out: dict[bytes, bytes] = {}
    for name, value in scope.get("headers", []):
        out.setdefault(name, value)
    return out


async def _send_json(send: Send, status: int, detail: str) -> None:
    body = json.dumps({"detail": detail}).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    if status == 401:
        headers.append((b"www-authenticate", b"Bearer"))
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})
