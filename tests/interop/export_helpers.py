"""Helpers of the export tests: small Stage-2 recordings with smooth wrist images.

(Not in conftest.py: other test folders import their own `conftest` by name.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dexforce_core.hand import JOINT_NAMES
from dexforce_core.recording import Frame, RecordingMeta, RecordingWriter
from dexforce_core.recording.paths import recording_file

TASK = "flip_box"  # registered: its description is the LeRobot task string
FINGERS = ("ff", "th")
HW = (48, 64)


def image(i: int, seed: int, hw: tuple[int, int] = HW) -> np.ndarray:
    """A smooth camera-like image: gradients and a disc that moves with the frame."""
    h, w = hw
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    cx, cy = (w / 2 + 0.3 * w * np.sin(0.1 * i + seed)), h / 2
    disc = ((xx - cx) ** 2 + (yy - cy) ** 2 < (0.2 * h) ** 2) * 90.0
    rgb = np.stack([40 + 2 * xx + disc, 60 + 3 * yy, 120 + 0.5 * (xx + yy) - disc / 2], -1)
    return np.clip(rgb, 0, 255).astype(np.uint8)


def frames(n: int, seed: int, *, images: bool = True, targets: bool = True) -> list[Frame]:
    rng = np.random.default_rng(seed)
    k = len(FINGERS)
    out = []
    for i in range(n):
        x_o = 0.1 + 0.01 * np.sin(0.2 * i + np.arange(3 * k).reshape(k, 3) + seed)
        f = rng.normal(size=(k, 3))
        out.append(
            Frame(
                t=i / 30,
                x_o=x_o,
                f=f,
                moment=0.01 * rng.normal(size=(k, 3)),
                contact=np.linalg.norm(f, axis=1) > 0.55,
                q=rng.normal(size=16),
                qd=rng.normal(size=16),
                tau=rng.normal(size=16),
                targets=x_o + 0.0045 * f if targets else None,
                objects={"box": (rng.normal(size=3), np.array([1.0, 0, 0, 0]))},
                image=image(i, seed) if images else None,
            )
        )
    return out


def write_replay(
    data_dir: Path,
    rec_id: str,
    n: int = 45,
    *,
    seed: int = 0,
    task: str = TASK,
    stage: str = "replay",
    success: str | None = "success",
    **kw,
) -> Path:
    """A finished recording `<data_dir>/<task>/<rec_id>.mcap` of `n` frames at 30 Hz."""
    path = recording_file(data_dir, task, rec_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = RecordingMeta(task=task, seed=seed, stage=stage, fingers=FINGERS, k_f=0.0045)
    with RecordingWriter(path, meta, joint_names=JOINT_NAMES, image_format="png") as writer:
        for frame in frames(n, seed, **kw):
            writer.write(frame)
        writer.finish(success=success)
    return path
