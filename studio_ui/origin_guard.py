"""Refuse viser websocket connections that do not come from a loopback page.

viser 1.1 checks no Origin and no Host on its websocket, so any web page the user has
open could connect to ws://127.0.0.1:<port> and press the studio's buttons (a
cross-site websocket hijack), and a DNS-rebinding page could do the same under its own
host name. Binding 127.0.0.1 stops other machines, not other pages. The guard closes
(code 1008) every connection whose Host is not a loopback name or whose Origin is not
a loopback http(s) origin, before viser sends it anything. Clients that send no Origin
(not browsers) are let in: they are not driven by a web page.

viser has no hook for this, so the guard is put first in its websocket server's
connect callbacks (private attributes, named and checked in `viser_private`), from the
event loop, and connections accepted before it was installed are checked too.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Mapping
from urllib.parse import urlsplit

import viser

from server.settings import is_loopback
from studio_ui import viser_private

log = logging.getLogger(__name__)

POLICY_VIOLATION = 1008


def allowed(headers: Mapping[str, str]) -> bool:
    """Whether a websocket handshake's Host and Origin headers are loopback (each at most
    once; a repeated header is refused)."""
    hosts, origins = _all(headers, "Host"), _all(headers, "Origin")
    if len(hosts) != 1 or len(origins) > 1 or not is_loopback(_hostname(hosts[0])):
        return False
    if not origins:
        return True
    origin = origins[0]
    parts = urlsplit(origin)
    return parts.scheme in ("http", "https") and is_loopback(parts.hostname or "")


def install_origin_guard(server: viser.ViserServer) -> None:
    """Install the guard on `server` (see the module docstring); blocks until it is active.
    Raises `viser_private.ViserChangedError` when viser's internals moved."""
    viser_private.check(server)
    ws = server._websock_server

    async def check(raw) -> None:
        headers = raw.request.headers
        if not allowed(headers):
            log.warning(
                "refused a viser websocket from Origin %s, Host %s",
                _all(headers, "Origin"),
                _all(headers, "Host"),
            )
            await raw.close(POLICY_VIOLATION, "origin not allowed")

    async def guard(conn) -> None:
        raw = ws._live_connections.get(conn.client_id)
        if raw is not None:
            await check(raw)

    async def install() -> None:
        # A new list, not an insert: a handshake iterating the old list is unaffected,
        # and every connection it belongs to is in _live_connections, checked below.
        ws._client_connect_cb = [guard, *ws._client_connect_cb]
        for raw in list(ws._live_connections.values()):
            await check(raw)

    asyncio.run_coroutine_threadsafe(install(), server.get_event_loop()).result(timeout=10)


def _all(headers: Mapping[str, str], name: str) -> list[str]:
    get_all = getattr(headers, "get_all", None)  # websockets' Headers keeps repeats
    if get_all is not None:
        return list(get_all(name))
    value = headers.get(name)
    return [] if value is None else [value]


def _hostname(host: str) -> str:
    """The name part of a Host header: `127.0.0.1:8080` -> `127.0.0.1`, `[::1]:80` -> `::1`."""
    if host.startswith("["):
        return host[1:].partition("]")[0]
    return host.rpartition(":")[0] if host.count(":") == 1 else host
