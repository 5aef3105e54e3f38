"""The scene a recording was made in, as files: its MJCF and the assets the MJCF names.

A recording stores the compiled scene as the attachment `scene.xml` and, beside it, every
file that MJCF names (meshes, height fields, textures) as an attachment whose name is the
path MuJoCo looks the file up by: the compiler's `meshdir` / `texturedir` / `assetdir`
joined with the element's `file`, e.g. "assets/base_link.stl". Every attachment other
than `scene.xml` and the arrays cache is such an asset, so any MCAP reader rebuilds the
model from the file alone:

    assets = {a.name: a.data for a in attachments if a.name not in RESERVED}
    model = mujoco.MjModel.from_xml_string(xml, assets)
"""

from __future__ import annotations

import posixpath
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from typing import TYPE_CHECKING

from dexforce_core.errors import ConfigError, RecordingError
from dexforce_core.recording import array_cache
from dexforce_core.recording import topics as tp

if TYPE_CHECKING:
    import mujoco

RESERVED = frozenset({tp.SCENE_ATTACHMENT, array_cache.ATTACHMENT_NAME})
"""Attachment names that are not scene assets."""

# Which compiler directory an element's `file` is relative to (MuJoCo's XML reference).
_DIR_OF = {"mesh": "meshdir", "skin": "meshdir", "hfield": "meshdir", "texture": "texturedir"}
_MEDIA_TYPES = {".stl": "model/stl", ".obj": "model/obj", ".png": "image/png"}


def referenced_files(scene_xml: str) -> list[str]:
    """The asset paths `scene_xml` names, in document order, each once.

    Raises:
        ConfigError: `scene_xml` is not XML.
    """
    try:
        root = ET.fromstring(scene_xml)
    except ET.ParseError as exc:
        raise ConfigError(f"the scene MJCF is not valid XML: {exc}") from None
    dirs = {"meshdir": "", "texturedir": ""}
    for compiler in root.iter("compiler"):
        asset_dir = compiler.get("assetdir")
        for key in dirs:
            dirs[key] = compiler.get(key, asset_dir if asset_dir is not None else dirs[key])
    out: list[str] = []
    for tag, dir_key in _DIR_OF.items():
        for element in root.iter(tag):
            name = element.get("file")
            if name:
                out.append(posixpath.join(dirs[dir_key], name) if dirs[dir_key] else name)
    return list(dict.fromkeys(out))


def check_assets(assets: Mapping[str, bytes]) -> dict[str, bytes]:
    """`assets` as a plain dict after checking names (non-empty text, not reserved) and
    contents (bytes); ConfigError otherwise."""
    if not isinstance(assets, Mapping):
        raise ConfigError(f"scene assets must map names to bytes, got {type(assets).__name__}")
    out: dict[str, bytes] = {}
    for name, data in assets.items():
        if not isinstance(name, str) or not name or name in RESERVED:
            raise ConfigError(
                f"scene asset name {name!r} is not allowed: use the path the MJCF names "
                f"(not {', '.join(sorted(RESERVED))})"
            )
        if not isinstance(data, bytes | bytearray | memoryview):
            raise ConfigError(f"scene asset {name!r} must be bytes, got {type(data).__name__}")
        out[name] = bytes(data)
    return out


def media_type(name: str) -> str:
    """The media type an asset attachment is stored with (by its file extension)."""
    return _MEDIA_TYPES.get(posixpath.splitext(name)[1].lower(), "application/octet-stream")


def compile_scene(scene_xml: str, assets: Mapping[str, bytes]) -> mujoco.MjModel:
    """Compile `scene_xml` with `assets` alone (no file system, no Menagerie).

    Raises:
        RecordingError: it does not compile (the message names the missing files, if any).
    """
    import mujoco

    try:
        return mujoco.MjModel.from_xml_string(scene_xml, dict(assets))
    except ValueError as exc:
        try:
            missing = [n for n in referenced_files(scene_xml) if n not in assets]
        except ConfigError:
            missing = []
        hint = f" (files it names that are missing: {', '.join(missing)})" if missing else ""
        raise RecordingError(f"the scene MJCF does not compile{hint}: {exc}") from None
