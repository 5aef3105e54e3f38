"""`FrameLoop`: the one thread that pushes frames to the page.

It calls `tick()` at `hz`, and at once when woken (a slider moved, k_f changed), so a
scrub is drawn without waiting for the next tick. Everything a frame draws is sent by
`tick` inside one `server.atomic()` block; GUI callbacks only change state and wake
the loop, so no two threads draw at once.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

log = logging.getLogger(__name__)
ERROR_LOG_EVERY_S = 5.0


class FrameLoop:
    """Runs `tick(now)` at up to `hz` per second in a daemon thread, and on `wake()`;
    `on_exit()` runs in that thread when it stops (e.g. to free its GL context)."""

    def __init__(
        self,
        tick: Callable[[float], None],
        hz: float = 60.0,
        on_exit: Callable[[], None] | None = None,
    ) -> None:
        self._tick, self._on_exit = tick, on_exit
        self._period = 1.0 / hz
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="studio-frames", daemon=True)
            self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def wake(self) -> None:
        """Draw a frame now (any thread, cheap; safe from the event loop)."""
        self._wake.set()

    def _run(self) -> None:
        next_t = time.perf_counter()
        last_error = -ERROR_LOG_EVERY_S
        while not self._stop.is_set():
            self._wake.wait(max(0.0, next_t - time.perf_counter()))
            self._wake.clear()
            if self._stop.is_set():
                break
            now = time.perf_counter()
            try:
                self._tick(now)
            except Exception:  # a bad frame must not end the page's updates
                if now - last_error >= ERROR_LOG_EVERY_S:
                    log.exception("frame failed (repeats are logged every %g s)", ERROR_LOG_EVERY_S)
                    last_error = now
            if now >= next_t:  # a regular tick; a wake-up keeps the schedule
                next_t = max(next_t + self._period, now)
        if self._on_exit is not None:
            try:
                self._on_exit()
            except Exception:  # stopping goes on
                log.exception("frame loop exit hook failed")
