"""The browser studio: a viser page over the server's services (see `Studio`).

Assignments to a viser handle's `.value` carry `# type: ignore[misc]`: viser 1.1
defines that property's setter apart from its getter, which mypy reads as read-only.
"""

from studio_ui.app import create_studio_app, start_viser
from studio_ui.origin_guard import install_origin_guard
from studio_ui.studio import Studio, StudioCfg

__all__ = ["Studio", "StudioCfg", "create_studio_app", "install_origin_guard", "start_viser"]
