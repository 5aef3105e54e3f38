"""Episodes to and from recordings: ids, file layout, metadata."""

from __future__ import annotations

import datetime as dt
import secrets
from pathlib import Path

import numpy as np

from dexforce_core.errors import ConfigError
from dexforce_core.hand import JOINT_NAMES
from dexforce_core.pipeline.episodes import Episode
from dexforce_core.recording import Frame, RecordingMeta, RecordingReader, RecordingWriter
from dexforce_core.tasks import FRAME_HZ, TaskEnv

STAGE_PREFIX = {"kinesthetic": "kin", "replay": "rep", "rollout": "out"}


def new_id(stage: str, seed: int) -> str:
    """A unique, sortable recording id such as `kin-s003-20261213-054012-9f2c`."""
    now = dt.datetime.now(dt.UTC).strftime("%Y%m%d-%H%M%S")
    return f"{STAGE_PREFIX[stage]}-s{seed:03d}-{now}-{secrets.token_hex(2)}"


def recording_path(data_dir: Path | str, task: str, rec_id: str) -> Path:
    folder = Path(data_dir) / task
    folder.mkdir(parents=True, exist_ok=True)
    return folder / f"{rec_id}.mcap"


def episode_frames(ep: Episode) -> list[Frame]:
    names, link_pos, link_quat = (
        ep.links if ep.links else ((), np.zeros((ep.n_frames, 0, 3)), np.zeros((ep.n_frames, 0, 4)))
    )
    frames = []
    for i in range(ep.n_frames):
        s = ep.sensed
        frames.append(
            Frame(
                t=float(ep.t[i]),
                x_o=s["x_o"][i],
                f=s["f"][i],
                moment=s["moment"][i],
                contact=s["contact"][i],
                q=s["q"][i],
                qd=s["qd"][i],
                tau=s["tau"][i],
                targets=None if ep.targets is None else ep.targets[i],
                operator=None if ep.operator is None else ep.operator[i],
                objects={n: (p[i], q[i]) for n, (p, q) in ep.objects.items()},
                links={n: (link_pos[i, j], link_quat[i, j]) for j, n in enumerate(names)},
                image=None if ep.images is None else ep.images[i],
            )
        )
    return frames


def write_episode(
    ep: Episode,
    env: TaskEnv,
    path: Path,
    *,
    stage: str,
    seed: int,
    k_f: float | None = None,
    source_id: str | None = None,
    extra: dict | None = None,
    k_p: float = 310.0,
    k_v: float = 2.0,
) -> Path:
    """Write `ep` as a finished, labelled recording at `path`."""
    meta = RecordingMeta(
        task=env.info.name,
        seed=seed,
        stage=stage,
        fingers=env.info.fingers,
        rate_hz=FRAME_HZ,
        timestep=float(env.model.opt.timestep),
        k_p=k_p,
        k_v=k_v,
        k_f=k_f,
        source_id=source_id,
        extra={"init": ep.init, "variant": env.variant, **(extra or {})},
    )
    with RecordingWriter(path, meta, joint_names=JOINT_NAMES, scene_xml=env.scene_xml) as writer:
        for frame in episode_frames(ep):
            writer.write(frame)
        return writer.finish(success=ep.outcome.label, reason=ep.outcome.reason)


def load_demo(path: Path | str) -> tuple[RecordingReader, dict, str, dict[str, np.ndarray]]:
    """Open a recording that can be replayed: returns (reader, init, variant, arrays)."""
    reader = RecordingReader(path)
    init = reader.meta.extra.get("init")
    if not isinstance(init, dict):
        raise ConfigError(
            f"{path} has no initial configuration (meta extra 'init'); cannot replay it"
        )
    return reader, init, str(reader.meta.extra.get("variant", "default")), reader.arrays()
