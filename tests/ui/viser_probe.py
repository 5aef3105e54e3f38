"""`ViserProbe`: a headless client of the studio page over a real websocket.

It speaks viser's wire protocol the way the browser does -- it sends GUI updates and
gizmo drags as client messages and decodes every window the server sends back,
timestamping each message on arrival -- so tests and `benchmarks/bench_ui.py` can
drive the page and measure it without a browser. A test tool: it is not shipped with the
studio (it lives beside the tests, and `benchmarks/bench_ui.py` borrows it).
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import msgspec
import viser
import websockets
import zstandard
from viser import _messages
from websockets.typing import Origin, Subprotocol


@dataclass(frozen=True)
class Received:
    """One message from the server: arrival time (perf_counter s) and its fields."""

    t: float
    type: str
    fields: dict[str, Any]


class ViserProbe:
    """Connects to `url` (ws://host:port) with `origin`; a context manager.

    With `handshake` it reports a camera (viser only dispatches GUI events from clients
    that did) and waits until the server's backlog has been replayed. ConnectionError
    when the server closes the connection (its code and reason in the message).
    """

    def __init__(
        self, url: str, origin: str | None = "http://127.0.0.1", handshake: bool = True
    ) -> None:
        self._url, self._origin = url, origin
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True)
        self._cond = threading.Condition()
        self.received: list[Received] = []
        self.closed: str | None = None
        self._ws: Any = None
        self._thread.start()
        self._run(self._connect())
        if handshake:
            self._handshake()

    def _handshake(self) -> None:
        self.send(
            _messages.ViewerCameraMessage(
                wxyz=(1.0, 0.0, 0.0, 0.0),
                position=(0.3, -0.3, 0.3),
                fov=1.0,
                near=0.01,
                far=100.0,
                image_height=720,
                image_width=1280,
                look_at=(0.0, 0.0, 0.0),
                up_direction=(0.0, 0.0, 1.0),
            )  # fmt: skip
        )
        self.wait_for(lambda m: m.type == "ReplayDoneMessage")  # the page is caught up

    # -- sending (what the browser sends) ----------------------------------------------

    def set_gui(self, handle: Any, value: Any) -> float:
        """Send a GUI value change for `handle` (as a user edit); returns the send time."""
        return self.send(_messages.GuiUpdateMessage(handle._impl.uuid, {"value": value}))

    def click(self, button: Any) -> float:
        return self.set_gui(button, True)

    def drag(self, name: str, position: tuple[float, float, float]) -> float:
        """Move the transform gizmo `name` to `position` (start, update, end)."""
        x, y, z = position
        self.send(_messages.TransformControlsDragStartMessage(name=name))
        t = self.send(
            _messages.TransformControlsUpdateMessage(
                name=name, wxyz=(1.0, 0.0, 0.0, 0.0), position=(float(x), float(y), float(z))
            )
        )
        self.send(_messages.TransformControlsDragEndMessage(name=name))
        return t

    def send(self, message: _messages.Message) -> float:
        data = msgspec.msgpack.encode(message.as_serializable_dict())
        t = time.perf_counter()
        try:
            self._run(self._ws.send(data))
        except websockets.ConnectionClosed as exc:
            raise ConnectionError(f"the server closed the connection: {exc}") from None
        return t

    # -- receiving ---------------------------------------------------------------------

    def wait_for(
        self, match: Callable[[Received], bool], after: float = 0.0, timeout: float = 10.0
    ) -> Received:
        """The first message received after time `after` that `match`es; TimeoutError."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for msg in self.received:
                    if msg.t >= after and match(msg):
                        return msg
                if self.closed is not None:
                    raise ConnectionError(f"the server closed the connection: {self.closed}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError("no matching message")
                self._cond.wait(left)

    def clear(self) -> None:
        with self._cond:
            self.received.clear()

    def close(self) -> None:
        if self._ws is not None:
            self._run(self._ws.close())
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5)

    def __enter__(self) -> ViserProbe:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- internals ---------------------------------------------------------------------

    def _run(self, coro):
        return asyncio.run_coroutine_threadsafe(coro, self._loop).result(timeout=10)

    async def _connect(self) -> None:
        self._ws = await websockets.connect(
            self._url,
            subprotocols=[Subprotocol(f"viser-v{viser.__version__}")],
            origin=None if self._origin is None else Origin(self._origin),
            max_size=None,
        )
        self._loop.create_task(self._receive())

    async def _receive(self) -> None:
        dctx = zstandard.ZstdDecompressor()
        try:
            async for raw in self._ws:
                t = time.perf_counter()
                size = int.from_bytes(raw[:8], "little")
                compressed = int.from_bytes(raw[8:16], "little")
                inner = msgspec.msgpack.decode(
                    dctx.decompress(raw[16 : 16 + compressed], max_output_size=size)
                )
                batch = [Received(t, m.get("type", ""), m) for m in inner["messages"]]
                with self._cond:
                    self.received.extend(batch)
                    self._cond.notify_all()
        except websockets.ConnectionClosed as exc:
            with self._cond:
                self.closed = str(exc)
                self._cond.notify_all()
        finally:
            with self._cond:
                if self.closed is None:
                    self.closed = "closed"
                self._cond.notify_all()
