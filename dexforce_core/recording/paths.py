"""File names of recordings: `<id>.mcap`, `<id>.mcap.partial` while written; atomic publish."""

from __future__ import annotations

import os
from pathlib import Path

from dexforce_core.errors import ConfigError

SUFFIX = ".mcap"
PARTIAL_SUFFIX = ".partial"


def partial_path_for(path: Path) -> Path:
    """Where a recording bound for `path` is written until it is finished."""
    return path.with_name(path.name + PARTIAL_SUFFIX)


def final_path_for(partial: Path) -> Path:
    """The finished name of a `.partial` file (ConfigError if it is not one)."""
    if not partial.name.endswith(SUFFIX + PARTIAL_SUFFIX):
        raise ConfigError(
            f"{partial} is not a partial recording; expected *{SUFFIX}{PARTIAL_SUFFIX}"
        )
    return partial.with_name(partial.name[: -len(PARTIAL_SUFFIX)])


def recording_id_from_path(path: Path | str) -> str:
    """The recording id of a file: its name without `.mcap` (and `.partial`).

    `recordings/flip_box/20250101-demo-3.mcap` -> "20250101-demo-3".
    """
    name = Path(path).name
    if name.endswith(PARTIAL_SUFFIX):
        name = name[: -len(PARTIAL_SUFFIX)]
    if not name.endswith(SUFFIX) or len(name) == len(SUFFIX):
        raise ConfigError(f"{path} is not a recording file; expected <id>{SUFFIX}")
    return name[: -len(SUFFIX)]


def fsync_dir(folder: Path) -> None:
    """Make a rename inside `folder` durable (no-op where directories cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def publish(tmp: Path, final: Path) -> None:
    """Atomically move the fsynced file `tmp` to `final` (same folder) and fsync the folder."""
    os.replace(tmp, final)
    fsync_dir(final.parent)
