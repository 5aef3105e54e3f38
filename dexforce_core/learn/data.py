"""Stage-2 recordings -> training episodes (dicts of arrays, see `features`).

Decoding is cached per file (path, size, mtime) in the process, so an epoch, a second
run or an evaluation never re-reads the MCAP files.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from dexforce_core.errors import ConfigError
from dexforce_core.recording import RecordingReader
from dexforce_core.tasks import get_task


def primary_object(task: str) -> str | None:
    """The object whose pose the state observations carry (a task's first object)."""
    names = get_task(task).object_names
    return names[0] if names else None


def episode_from_recording(path: Path | str, images: bool = False) -> dict[str, np.ndarray]:
    """Arrays of one recording: t, x_o, f, moment, contact, targets, object_pose (T, 7)
    where the recording tracked the task's object (a real robot's does not: only image
    observations then), goal (T, 3) where the task has a goal marker and, with `images`,
    image (T, H, W, 3) uint8 (the wrist image at each frame)."""
    p = Path(path)
    stat = p.stat()
    return dict(_cached(str(p.resolve()), stat.st_size, stat.st_mtime_ns, images))


@functools.lru_cache(maxsize=512)
def _cached(path: str, size: int, mtime_ns: int, images: bool) -> dict[str, np.ndarray]:
    with RecordingReader(path) as reader:
        return _episode(reader, images)


def _episode(reader: RecordingReader, images: bool) -> dict[str, np.ndarray]:
    path = reader.path
    a = reader.arrays()
    ep: dict[str, np.ndarray] = {k: a[k] for k in ("t", "x_o", "f", "moment", "contact") if k in a}
    if "targets" in a:
        ep["targets"] = a["targets"]
    init = reader.meta.extra.get("init")
    try:
        goal = get_task(reader.meta.task).goal(init) if isinstance(init, dict) else None
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: its initial configuration has no usable goal ({exc})") from None
    if goal is not None:
        ep["goal"] = np.tile(np.asarray(goal, dtype=np.float64), (len(a["t"]), 1))
    obj = primary_object(reader.meta.task)
    if obj is not None and f"objects/{obj}/pos" in a:
        ep["object_pose"] = np.concatenate(
            [a[f"objects/{obj}/pos"], a[f"objects/{obj}/quat"]], axis=1
        )
    if images:
        if not reader.has_images:
            raise ConfigError(
                f"{path} has no wrist images; replay it with images to train an rgb policy"
            )
        frames = [reader.image_at(t) for t in a["t"]]
        ep["image"] = np.stack([f for f in frames if f is not None])
    return ep


def load_episodes(paths: Sequence[Path | str], images: bool = False) -> list[dict[str, np.ndarray]]:
    if not paths:
        raise ConfigError("no recordings given to train on")
    return [episode_from_recording(p, images) for p in paths]
