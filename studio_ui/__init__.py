"""The browser studio: a viser page over the server's services (see `Studio`).

Assignments to a viser handle's `.value` carry `# type: ignore[misc]`: viser 1.1
defines that property's setter apart from its getter, which mypy reads as read-only.

The public names load on first use, so `studio_ui.cli` (the console entry point) starts
without importing viser, trimesh and mjviser.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Studio": "studio_ui.studio",
    "StudioCfg": "studio_ui.studio",
    "create_studio_app": "studio_ui.app",
    "start_viser": "studio_ui.app",
    "install_origin_guard": "studio_ui.origin_guard",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'studio_ui' has no attribute {name!r}")
