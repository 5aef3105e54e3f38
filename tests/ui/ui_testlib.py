"""Names and helpers shared by the studio tests (a unique module name: tests/ has no
__init__.py, so test helpers are imported by their own name)."""

from __future__ import annotations

import time
from collections.abc import Callable

TASK = "slide_cube"
DEMO = "kin-s000-demo"


def eventually(check: Callable[[], object], timeout: float = 10.0, what: str = "condition"):
    """Poll `check` until it returns a truthy value (returned) or `timeout` s pass.

    A KeyError from `check` counts as "not yet": the page builds its handles (overlays
    per finger) on its frame thread, after the call that asked for them returns."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            value = check()
        except KeyError:
            if time.monotonic() > deadline:
                raise
            value = None
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def drawn(studio, rec_id: str) -> bool:
    """Whether the studio's frame thread has drawn recording `rec_id` on the timeline (the
    page opens on the live scene, so frames are drawn before any recording is)."""
    tl = studio.timeline
    return not tl.slider.disabled and rec_id in tl.readout.content
