"""Helpers of the server tests (a unique module name: every tests/ folder has a conftest)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dexforce_core.recording import Frame, RecordingMeta, RecordingWriter

JOINTS = ("j0", "j1")
TOKEN = "test-token-123"


def make_recording(
    path: Path,
    task: str = "slide_cube",
    stage: str = "kinesthetic",
    n: int = 90,
    success: str | None = None,
    fingers: tuple[str, ...] = ("ff",),
    force_n: float = 1.0,
    source_id: str | None = None,
) -> Path:
    """A real recording of `n` frames at 30 Hz: the fingertip moves along x pressing
    `force_n` N down."""
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = RecordingMeta(task=task, seed=0, stage=stage, fingers=fingers, source_id=source_id)
    k = len(fingers)
    with RecordingWriter(path, meta, joint_names=JOINTS, scene_xml="<mujoco/>") as w:
        for i in range(n):
            t = i / 30.0
            w.write(
                Frame(
                    t=t,
                    x_o=np.tile([0.01 * i, 0.0, 0.1], (k, 1)),
                    f=np.tile([0.0, 0.0, -force_n], (k, 1)),
                    moment=np.zeros((k, 3)),
                    contact=np.ones(k, dtype=bool),
                    q=np.array([0.1 * t, 0.0]),
                    qd=np.zeros(2),
                    tau=np.zeros(2),
                )
            )
        w.finish(success=success)
    return path
