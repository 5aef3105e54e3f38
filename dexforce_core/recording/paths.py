"""Where recordings live and what they are called: the one definition of the layout.

A data folder holds `<task>/<id>.mcap` (and `<id>.mcap.partial` while one is written,
published atomically when finished). Ids are made by `new_id`: sortable, unique, and
naming the stage and seed, e.g. `kin-s003-20261213-054012-9f2c`.
"""

from __future__ import annotations

import datetime as dt
import os
import secrets
from pathlib import Path

from dexforce_core.errors import ConfigError
from dexforce_core.kinds import Stage

SUFFIX = ".mcap"
PARTIAL_SUFFIX = ".partial"
STAGE_PREFIX: dict[Stage, str] = {"kinesthetic": "kin", "replay": "rep", "rollout": "out"}


def new_id(stage: Stage, seed: int) -> str:
    """A new recording id: stage prefix, seed, UTC time and 16 random bits."""
    now = dt.datetime.now(dt.UTC).strftime("%Y%m%d-%H%M%S")
    return f"{STAGE_PREFIX[stage]}-s{seed:03d}-{now}-{secrets.token_hex(2)}"


def recording_file(data_dir: Path | str, task: str, rec_id: str) -> Path:
    """`<data_dir>/<task>/<rec_id>.mcap` (names are not checked here: callers that take
    names from users validate and confine them, see `server.paths`)."""
    return Path(data_dir) / task / f"{rec_id}{SUFFIX}"


def new_recording_file(data_dir: Path | str, task: str, stage: Stage, seed: int) -> Path:
    """The file of a new recording of `task` (its folder created), named by `new_id`."""
    path = recording_file(data_dir, task, new_id(stage, seed))
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def task_files(data_dir: Path | str, task: str) -> list[Path]:
    """The finished recording files of `task`, sorted by name."""
    folder = Path(data_dir) / task
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.glob(f"*{SUFFIX}") if p.is_file())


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
