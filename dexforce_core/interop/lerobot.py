"""LeRobot dataset v3.0 (`codebase_version` "v3.0", lerobot 0.6.1's `src/lerobot/datasets/`).

Layout written into a folder:

    meta/info.json                       fps, features, totals, path templates, splits
    meta/stats.json                      per feature: min max mean std count q01..q99
    meta/tasks.parquet                   index `task` (the task's description), task_index
    meta/episodes/chunk-000/file-000.parquet   per episode: index, tasks, length, data and
                                         video chunk/file, dataset_from/to_index, video
                                         from/to timestamps, stats/<feature>/<stat>
    meta/dexforce.json                   provenance: which recording each episode is
    data/chunk-000/file-000.parquet      one row per frame, one row group per episode
    videos/observation.images.wrist/chunk-000/file-000.mp4   every episode, back to back

Data columns: `observation.state` and `action` (fixed-size float32 lists, see
`episodes` for their elements), `timestamp` (float32, frame_index / fps), `frame_index`,
`episode_index`, `index` (global, contiguous, = row order) and `task_index` (int64).
LeRobot's reader finds an episode's frame `i` in the video at `from_timestamp + i / fps`.
One data file and one video file hold everything (LeRobot starts new files past
`data_files_size_in_mb` / `video_files_size_in_mb`; its reader reads either way).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from dexforce_core.interop.episodes import Episode, ExportCfg, Plan, load
from dexforce_core.interop.requirements import require
from dexforce_core.interop.stats import PixelHistogram, Stats, as_json, vector_stats
from dexforce_core.interop.video import VideoWriter, encoder_info
from dexforce_core.kinds import VideoCodec

CODEBASE_VERSION = "v3.0"
ROBOT_TYPE = "wonik_allegro_right"
IMAGE_KEY = "observation.images.wrist"
CHUNKS_SIZE, DATA_FILES_MB, VIDEO_FILES_MB = 1000, 100, 200
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
TASKS_PATH = "meta/tasks.parquet"
INDEX_FEATURES = ("frame_index", "episode_index", "index", "task_index")
Progress = Callable[[float, str], None]


def write_lerobot(
    plan: Plan,
    cfg: ExportCfg,
    folder: Path,
    *,
    task_text: str,
    codec: VideoCodec = "av1",
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Write `plan`'s episodes as a LeRobot v3.0 dataset into `folder` (empty).

    `task_text` is the task string of every frame (LeRobot's language instruction).
    Returns a summary: episodes, frames, files written. Raises ConfigError or
    RecordingError (the caller discards the folder)."""
    pa, pq = require("pyarrow"), require("pyarrow.parquet")
    data_file = folder / DATA_PATH.format(chunk_index=0, file_index=0)
    data_file.parent.mkdir(parents=True)
    video = None
    if cfg.images and plan.image_shape is not None:
        video_file = folder / VIDEO_PATH.format(video_key=IMAGE_KEY, chunk_index=0, file_index=0)
        video_file.parent.mkdir(parents=True)
        video = VideoWriter(video_file, cfg.fps, *plan.image_shape[:2], codec=codec)
    writer = pq.ParquetWriter(data_file, _data_schema(pa, plan), compression="snappy")
    columns: dict[str, list[np.ndarray]] = {}
    pixels = PixelHistogram()
    rows, start, n = [], 0, len(plan.sources)
    try:
        for e, source in enumerate(plan.sources):
            ep = load(source, cfg)
            episode_columns = _columns(ep, e, start)
            writer.write_table(_table(pa, episode_columns))  # one row group per episode
            for key, values in episode_columns.items():
                columns.setdefault(key, []).append(values)
            stats = {key: vector_stats(values) for key, values in episode_columns.items()}
            row = _episode_row(e, len(ep.timestamp), start, task_text)
            if video is not None and ep.images is not None:
                row.update(_video_row(video, ep.images, cfg.fps))
                stats[IMAGE_KEY] = _pixels(ep.images, pixels)
            row.update(_stats_columns(stats))
            rows.append(row)
            start += len(ep.timestamp)
            if progress is not None:
                progress(0.95 * (e + 1) / n, f"LeRobot: episode {e + 1}/{n} ({source.id})")
    finally:
        writer.close()
        if video is not None:
            video.close()
    totals = {k: vector_stats(np.concatenate(v)) for k, v in columns.items()}
    if video is not None:
        totals[IMAGE_KEY] = pixels.stats()
    _write_meta(pa, pq, folder, plan, cfg, rows, totals, task_text, codec if video else None)
    return {"format": "lerobot", "episodes": n, "frames": start, "fps": cfg.fps}


def _columns(ep: Episode, episode_index: int, start: int) -> dict[str, np.ndarray]:
    n = len(ep.timestamp)
    return {
        "observation.state": ep.state,
        "action": ep.action,
        "timestamp": ep.timestamp,
        "frame_index": np.arange(n, dtype=np.int64),
        "episode_index": np.full(n, episode_index, dtype=np.int64),
        "index": np.arange(start, start + n, dtype=np.int64),
        "task_index": np.zeros(n, dtype=np.int64),
    }


def _data_schema(pa: Any, plan: Plan) -> Any:
    return pa.schema(
        [
            ("observation.state", pa.list_(pa.float32(), len(plan.state_names))),
            ("action", pa.list_(pa.float32(), len(plan.action_names))),
            ("timestamp", pa.float32()),
            *((name, pa.int64()) for name in INDEX_FEATURES),
        ]
    )


def _table(pa: Any, columns: dict[str, np.ndarray]) -> Any:
    arrays = {}
    for key, values in columns.items():
        if values.ndim == 2:  # fixed-size lists of float32
            flat = pa.array(np.ascontiguousarray(values).ravel(), type=pa.float32())
            arrays[key] = pa.FixedSizeListArray.from_arrays(flat, values.shape[1])
        else:
            arrays[key] = pa.array(values)
    return pa.table(arrays)


def _episode_row(e: int, length: int, start: int, task_text: str) -> dict[str, Any]:
    return {
        "episode_index": e,
        "tasks": [task_text],
        "length": length,
        "data/chunk_index": 0,
        "data/file_index": 0,
        "dataset_from_index": start,
        "dataset_to_index": start + length,
        "meta/episodes/chunk_index": 0,
        "meta/episodes/file_index": 0,
    }


def _video_row(video: VideoWriter, images: np.ndarray, fps: int) -> dict[str, Any]:
    from_ts = video.frames / fps
    video.write(images)
    prefix = f"videos/{IMAGE_KEY}"
    return {
        f"{prefix}/chunk_index": 0,
        f"{prefix}/file_index": 0,
        f"{prefix}/from_timestamp": from_ts,
        f"{prefix}/to_timestamp": video.frames / fps,
    }


def _stats_columns(stats: dict[str, Stats]) -> dict[str, list]:
    """An episode's stats as its row's `stats/<feature>/<stat>` columns."""
    return {f"stats/{k}/{s}": v.tolist() for k, st in stats.items() for s, v in st.items()}


def _pixels(images: np.ndarray, total: PixelHistogram) -> Stats:
    episode = PixelHistogram()
    episode.add(images)
    total.merge(episode)
    return episode.stats()


def features(plan: Plan, video: dict[str, Any] | None) -> dict[str, Any]:
    """info.json's `features`: ours, then LeRobot's built-in ones (its order)."""
    out: dict[str, Any] = {
        "observation.state": {
            "dtype": "float32",
            "shape": [len(plan.state_names)],
            "names": list(plan.state_names),
        }
    }
    if video is not None and plan.image_shape is not None:
        out[IMAGE_KEY] = {
            "dtype": "video",
            "shape": list(plan.image_shape),
            "names": ["height", "width", "channels"],
            "info": video,
        }
    out["action"] = {
        "dtype": "float32",
        "shape": [len(plan.action_names)],
        "names": list(plan.action_names),
    }
    out["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
    for name in INDEX_FEATURES:
        out[name] = {"dtype": "int64", "shape": [1], "names": None}
    return out


def video_info(path: Path, codec: VideoCodec) -> dict[str, Any]:
    """The feature info LeRobot's `get_video_info` records, probed from the file."""
    av = require("av")
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        info = {
            "video.height": stream.height,
            "video.width": stream.width,
            "video.codec": stream.codec.canonical_name,
            "video.pix_fmt": stream.pix_fmt,
            "video.fps": int(stream.base_rate),
            "video.channels": 3,
            "has_audio": len(container.streams.audio) > 0,
        }
    return {**info, **encoder_info(codec), "is_depth_map": False}


def _write_meta(
    pa: Any,
    pq: Any,
    folder: Path,
    plan: Plan,
    cfg: ExportCfg,
    rows: list[dict[str, Any]],
    totals: dict[str, Stats],
    task_text: str,
    codec: VideoCodec | None,
) -> None:
    meta = folder / "meta"
    (meta / "episodes" / "chunk-000").mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(rows), folder / EPISODES_PATH, compression="snappy")
    pq.write_table(_tasks_table(pa, [task_text]), folder / TASKS_PATH)
    video = None
    if codec is not None:
        video_file = folder / VIDEO_PATH.format(video_key=IMAGE_KEY, chunk_index=0, file_index=0)
        video = video_info(video_file, codec)
    info = {
        "codebase_version": CODEBASE_VERSION,
        "fps": cfg.fps,
        "features": features(plan, video),
        "total_episodes": len(rows),
        "total_frames": sum(r["length"] for r in rows),
        "total_tasks": 1,
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILES_MB,
        "video_files_size_in_mb": VIDEO_FILES_MB,
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH if video is not None else None,
        "robot_type": ROBOT_TYPE,
        "splits": {"train": f"0:{len(rows)}"},
    }
    (meta / "info.json").write_text(json.dumps(info, indent=4))
    (meta / "stats.json").write_text(json.dumps(as_json(totals), indent=4))
    provenance = {
        "task": plan.task,
        "action": cfg.action,
        "recordings": [s.id for s in plan.sources],
        "skipped": [{"recording": p.name, "reason": why} for p, why in plan.skipped],
    }
    (meta / "dexforce.json").write_text(json.dumps(provenance, indent=2))


def _tasks_table(pa: Any, tasks: list[str]) -> Any:
    """tasks.parquet as pandas writes a DataFrame indexed by `task`: the index is a
    column named "task" and the pandas metadata names it the index (without it a
    pandas reader would see a RangeIndex and lose the task strings)."""
    table = pa.table(
        {"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks)}
    )
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": "task",
                "field_name": "task",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }
    return table.replace_schema_metadata({"pandas": json.dumps(pandas_meta)})
