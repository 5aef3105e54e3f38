"""The private parts of viser the studio relies on, named in one place and checked.

viser 1.1 has no public hook for refusing a websocket by its Origin, and no public
listing of scene nodes; the studio reaches into its internals for both (see
`origin_guard` and `scene`). pyproject pins viser to the 1.1 series; `check` turns a
viser that moved one of these into a clear error at start-up instead of a guard that
silently does nothing.
"""

from __future__ import annotations

import viser

from dexforce_core.errors import DexForceError

PINNED = "viser>=1.1,<1.2"
"""The viser versions these attributes were checked against (pyproject says the same)."""

# (object path from the ViserServer, attribute, what relies on it)
ATTRIBUTES = (
    ("server", "_websock_server", "origin_guard: the websocket server"),
    ("server._websock_server", "_client_connect_cb", "origin_guard: runs the guard first"),
    ("server._websock_server", "_live_connections", "origin_guard: the raw connections"),
    ("server.scene", "_handle_from_node_name", "scene: finds mjviser's nodes to remove"),
)


class ViserChangedError(DexForceError):
    """The installed viser lacks an internal the studio relies on."""


def check(server: viser.ViserServer) -> None:
    """Raise ViserChangedError naming every private attribute `server` lacks."""
    missing = []
    for owner, attr, use in ATTRIBUTES:
        obj: object = server
        for part in owner.split(".")[1:]:
            obj = getattr(obj, part, None)
        if obj is None or not hasattr(obj, attr):
            missing.append(f"{owner}.{attr} ({use})")
    if missing:
        raise ViserChangedError(
            f"viser {viser.__version__} lacks {', '.join(missing)}; the studio is tested "
            f"with {PINNED}: install that (pip install '{PINNED}') or update "
            f"studio_ui/viser_private.py"
        )
