"""The viser websocket refuses pages that are not served from loopback (CSWSH, DNS rebinding)."""

from __future__ import annotations

import pytest
import viser
from viser_probe import ViserProbe

from studio_ui import viser_private
from studio_ui.origin_guard import allowed, install_origin_guard


@pytest.fixture
def bare_server():
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


@pytest.mark.parametrize(
    ("headers", "ok"),
    [
        ({"Host": "127.0.0.1:8080", "Origin": "http://127.0.0.1:8080"}, True),
        ({"Host": "localhost:8080", "Origin": "http://localhost:3000"}, True),
        ({"Host": "[::1]:8080", "Origin": "http://[::1]:8080"}, True),
        ({"Host": "127.0.0.1:8080"}, True),  # not a browser
        ({"Host": "127.0.0.1:8080", "Origin": "http://evil.example"}, False),
        ({"Host": "127.0.0.1:8080", "Origin": "null"}, False),
        ({"Host": "127.0.0.1:8080", "Origin": "file://"}, False),
        ({"Host": "evil.example:8080", "Origin": "http://evil.example:8080"}, False),  # rebinding
        ({"Host": "127.0.0.1.evil.example", "Origin": "http://127.0.0.1"}, False),
        ({"Origin": "http://127.0.0.1"}, False),
    ],
)
def test_allowed(headers, ok):
    assert allowed(headers) is ok


def test_remote_origin_is_closed_before_anything_is_sent(bare_server):
    install_origin_guard(bare_server)
    url = f"ws://127.0.0.1:{bare_server.get_port()}"
    with ViserProbe(url, origin="http://evil.example", handshake=False) as evil:
        with pytest.raises(ConnectionError, match="1008"):
            evil.wait_for(lambda m: True, timeout=5)
        assert evil.received == []
    with ViserProbe(url, origin=f"http://127.0.0.1:{bare_server.get_port()}") as ok:
        assert ok.received and ok.closed is None


def test_connections_made_before_the_guard_are_checked(bare_server):
    url = f"ws://127.0.0.1:{bare_server.get_port()}"
    with ViserProbe(url, origin="http://evil.example") as early:  # let in: no guard yet
        install_origin_guard(bare_server)
        with pytest.raises(ConnectionError, match="1008"):
            early.wait_for(lambda m: False, timeout=5)


def test_viser_internals_the_studio_relies_on_are_there(bare_server):
    viser_private.check(bare_server)  # the pinned viser has them all


def test_a_viser_without_them_is_refused_with_a_clear_message(bare_server, monkeypatch):
    monkeypatch.delattr(type(bare_server._websock_server), "_client_connect_cb", raising=False)
    monkeypatch.delattr(bare_server._websock_server, "_client_connect_cb", raising=False)
    with pytest.raises(viser_private.ViserChangedError, match="_client_connect_cb.*viser>=1.1"):
        install_origin_guard(bare_server)
