"""Episodes to and from recordings: write an episode, read a demo back for replaying."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dexforce_core.errors import ConfigError
from dexforce_core.hand import JOINT_NAMES
from dexforce_core.interop.ros2_scene import SOURCE as IMPORTED_SOURCE
from dexforce_core.kinds import Stage
from dexforce_core.pipeline.episodes import Episode
from dexforce_core.recording import RecordingMeta, RecordingReader, RecordingWriter
from dexforce_core.recording.paths import recording_id_from_path
from dexforce_core.tasks import TaskEnv, task_names


def write_episode(
    ep: Episode,
    env: TaskEnv,
    path: Path,
    *,
    stage: Stage,
    seed: int,
    k_f: float | None = None,
    source_id: str | None = None,
    extra: dict | None = None,
) -> Path:
    """Write `ep` as a finished recording at `path`, labelled with its outcome; the
    metadata is `env.meta(...)` for the episode's initial configuration.

    On any failure (a full disk: StorageError) nothing is left at `path` or beside it:
    the episode is in memory, so a run that failed is repeated, not salvaged."""
    meta = env.meta(stage, seed, init=ep.init, k_f=k_f, source_id=source_id, extra=extra)
    writer = RecordingWriter(
        path, meta, joint_names=JOINT_NAMES, scene_xml=env.scene_xml, scene_assets=env.scene_assets
    )
    try:
        for frame in ep.frames:
            writer.write(frame)
        return writer.finish(success=ep.outcome.label, reason=ep.outcome.reason)
    except BaseException:
        writer.abort(keep=False)
        raise


@dataclass(frozen=True)
class Demo:
    """A recording read back for replaying (the file is closed).

    Attributes:
        id: the recording id.
        meta: its metadata.
        init: the initial configuration to reset the scene to.
        variant: the task variant it was made in.
        arrays: its per-frame arrays (`RecordingReader.arrays()`).
    """

    id: str
    meta: RecordingMeta
    init: dict
    variant: str
    arrays: dict[str, np.ndarray]

    @property
    def x_o(self) -> np.ndarray:
        return self.arrays["x_o"]

    @property
    def f(self) -> np.ndarray:
        return self.arrays["f"]


def check_replayable(meta: RecordingMeta, name: str) -> dict:
    """The initial configuration of a recording that can be replayed in simulation, or a
    ConfigError that says why it cannot and what to do."""
    init = meta.extra.get("init")
    if isinstance(init, dict):
        return init
    if meta.extra.get("source") == IMPORTED_SOURCE:
        raise ConfigError(
            f"{name} was imported from ROS 2 without --task, so it has no simulation scene "
            "to replay in. Import the bag again with --task NAME (the sim task it shows: "
            f"{', '.join(task_names())}) to replay it in Stage 2; its x_f can go to the "
            "real robot as it is (`dexforce targets`)"
        )
    raise ConfigError(f"{name} has no initial configuration (meta extra 'init'); cannot replay it")


def load_demo(path: Path | str) -> Demo:
    """Read a recording that can be replayed; ConfigError when it has no initial
    configuration (`check_replayable`), RecordingError when it cannot be read."""
    with RecordingReader(path) as reader:
        init = check_replayable(reader.meta, str(path))
        variant = str(reader.meta.extra.get("variant", "default"))
        return Demo(recording_id_from_path(path), reader.meta, init, variant, reader.arrays())
