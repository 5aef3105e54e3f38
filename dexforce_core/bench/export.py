"""Benchmark of the dataset export (`run()` -> dict): 50 five-second episodes, 128x128 images.

The recordings are synthetic frames written with `RecordingWriter`, not sim replays
(50 rendered replays would take minutes and time the renderer, not the export): the
frames of `bench.recording.synthetic_frames` (4 fingers, 16 joints, the cube, 17 links,
x_f targets) with a 128x128 JPEG wrist image every frame (a scrolling gradient), at 30
Hz, in slide_cube's real scene, so each file carries the hand meshes and /scene/models
as a studio recording does. Each format is timed end to end (check, read, write,
rename): LeRobot at 30 fps with AV1 and with h264, LeRobot at 10 fps (AV1), and the
Diffusion Policy zarr at 30 fps. Reported per run: seconds, exported frames per second,
output MB and its ratio to the MCAP files' MB; and the load average, since the machine
is shared.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from dexforce_core.bench.recording import JOINT_NAMES, RATE_HZ, synthetic_frames
from dexforce_core.interop.export import export
from dexforce_core.recording import RecordingMeta, RecordingWriter

RUNS: dict[str, dict[str, Any]] = {
    "lerobot_av1_30fps": {"format": "lerobot", "fps": 30, "video_codec": "av1"},
    "lerobot_h264_30fps": {"format": "lerobot", "fps": 30, "video_codec": "h264"},
    "lerobot_av1_10fps": {"format": "lerobot", "fps": 10, "video_codec": "av1"},
    "zarr_30fps": {"format": "zarr", "fps": 30},
}


def write_recordings(folder: Path, n: int, seconds: float) -> list[Path]:
    """`n` synthetic Stage-2 recordings of `seconds` with 128x128 images (see above)."""
    from dexforce_core.tasks import TaskEnv

    env = TaskEnv("slide_cube")
    scene = {"scene_xml": env.scene_xml, "scene_assets": env.scene_assets}
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(n):
        meta = RecordingMeta(
            task="slide_cube", seed=i, stage="replay", fingers=("ff", "mf", "rf", "th"), k_f=0.0045
        )
        path = folder / f"rep-{i:03d}.mcap"
        with RecordingWriter(path, meta, joint_names=JOINT_NAMES, **scene) as writer:
            for frame in synthetic_frames(int(seconds * RATE_HZ), seed=i, image_hw=128):
                writer.write(frame)
        paths.append(path)
    return paths


def run(n: int = 50, seconds: float = 5.0, quick: bool = False) -> dict[str, Any]:
    """Time every export of `n` recordings of `seconds` (3 of 1 s when `quick`)."""
    if quick:
        n, seconds = 3, 1.0
    work = Path(tempfile.mkdtemp(prefix="dexforce-bench-export-"))
    try:
        t0 = time.perf_counter()
        paths = write_recordings(work / "slide_cube", n, seconds)
        write_s = time.perf_counter() - t0
        mcap_mb = sum(p.stat().st_size for p in paths) / 1e6
        out: dict[str, Any] = {
            "episodes": n,
            "seconds_per_episode": seconds,
            "image_hw": 128,
            "recordings": "synthetic frames written with RecordingWriter (not sim replays)",
            "mcap_mb": mcap_mb,
            "write_recordings_s": write_s,
        }
        for name, kw in RUNS.items():
            kw = dict(kw)
            fmt = kw.pop("format")
            target = work / (f"{name}.zarr" if fmt == "zarr" else name)
            t0 = time.perf_counter()
            result = export(fmt, paths, target, **kw)
            elapsed = time.perf_counter() - t0
            out[name] = {
                "s": elapsed,
                "frames": result["frames"],
                "frames_per_s": result["frames"] / elapsed,
                "out_mb": result["size_bytes"] / 1e6,
                "out_vs_mcap": result["size_bytes"] / 1e6 / mcap_mb,
            }
            shutil.rmtree(target, ignore_errors=True)
        out["loadavg"] = list(os.getloadavg())
        out["cpus"] = os.cpu_count()
        return out
    finally:
        shutil.rmtree(work, ignore_errors=True)
