"""Diffusion Policy's ReplayBuffer layout (real-stanford/diffusion_policy,
`diffusion_policy/common/replay_buffer.py`), in zarr format 2 as its zarr-2 code reads it.

    DIR.zarr/
      meta/episode_ends  (E,) int64: cumulative exclusive end of each episode
      data/action        (N, Da) float32   x_f per used finger (or the next x_o), m
      data/state         (N, Ds) float32   x_o, f, moment per finger, then q (`episodes`)
      data/x_o           (N, n, 3) float32 observed fingertip positions, m, world
      data/f             (N, n, 3) float32 fingertip contact forces, N, world
      data/timestamp     (N,) float32      s since the episode's start (frame_index / fps)
      data/img           (N, H, W, 3) uint8  wrist images (unless images are off)

N = episode_ends[-1] frames in all. Every data array is chunked along time only (whole
frames per chunk, about 2 MB) and compressed with ReplayBuffer's default compressor,
Blosc lz4 clevel 5 without shuffle; episode_ends is uncompressed, as ReplayBuffer makes
it. The root's attributes name the source recordings, in episode order.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from dexforce_core.interop.episodes import Episode, ExportCfg, Plan, load
from dexforce_core.interop.requirements import require

TARGET_CHUNK_BYTES = 2_000_000
Progress = Callable[[float, str], None]


def write_zarr(
    plan: Plan, cfg: ExportCfg, folder: Path, *, progress: Progress | None = None
) -> dict[str, Any]:
    """Write `plan`'s episodes as a ReplayBuffer zarr into `folder` (empty); returns a
    summary. Raises ConfigError or RecordingError (the caller discards the folder)."""
    zarr, numcodecs = require("zarr"), require("numcodecs")
    blosc = numcodecs.Blosc(cname="lz4", clevel=5, shuffle=numcodecs.Blosc.NOSHUFFLE)
    root = zarr.open_group(str(folder), mode="w", zarr_format=2)
    n_total, n_fingers = plan.total_frames, len(plan.fingers)
    shapes: dict[str, tuple[tuple[int, ...], str]] = {
        "action": ((len(plan.action_names),), "float32"),
        "state": ((len(plan.state_names),), "float32"),
        "x_o": ((n_fingers, 3), "float32"),
        "f": ((n_fingers, 3), "float32"),
        "timestamp": ((), "float32"),
    }
    if cfg.images and plan.image_shape is not None:
        shapes["img"] = (plan.image_shape, "uint8")
    data = root.create_group("data")
    arrays = {
        key: data.create_array(
            key,
            shape=(n_total, *tail),
            chunks=(_chunk_length(tail, dtype, n_total), *tail),
            dtype=dtype,
            compressors=blosc,
        )
        for key, (tail, dtype) in shapes.items()
    }
    ends = np.cumsum([s.length for s in plan.sources], dtype=np.int64)
    start, n = 0, len(plan.sources)
    for e, source in enumerate(plan.sources):
        ep = load(source, cfg)
        for key, values in _values(ep).items():
            if key in arrays:
                arrays[key][start : start + len(values)] = values
        start += len(ep.timestamp)
        if progress is not None:
            progress((e + 1) / n, f"zarr: episode {e + 1}/{n} ({source.id})")
    meta = root.create_group("meta")
    episode_ends = meta.create_array(
        "episode_ends", shape=ends.shape, chunks=ends.shape, dtype="int64", compressors=None
    )
    episode_ends[:] = ends
    root.attrs.update({"recordings": [s.id for s in plan.sources], "fps": cfg.fps})
    return {"format": "zarr", "episodes": n, "frames": int(start), "fps": cfg.fps}


def _values(ep: Episode) -> dict[str, np.ndarray]:
    out = {
        "action": ep.action,
        "state": ep.state,
        "x_o": ep.x_o,
        "f": ep.f,
        "timestamp": ep.timestamp,
    }
    if ep.images is not None:
        out["img"] = ep.images
    return out


def _chunk_length(tail: tuple[int, ...], dtype: str, n_total: int) -> int:
    """Frames per chunk: about TARGET_CHUNK_BYTES of whole frames, at most all of them."""
    frame_bytes = int(np.prod(tail, dtype=np.int64)) * np.dtype(dtype).itemsize
    return int(max(1, min(n_total, TARGET_CHUNK_BYTES // max(frame_bytes, 1))))
