"""Helpers of the recording tests: deterministic frames and small recordings.

(Not in conftest.py: other test folders import their own `conftest` by name.)
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from dexforce_core.recording import Frame, RecordingMeta, RecordingWriter

JOINTS = tuple(f"{f}j{i}" for f in ("ff", "mf", "rf", "th") for i in range(4))
LINKS = ("palm", "ff_distal", "th_distal")
SCENE_XML = """<mujoco model="test">
  <worldbody>
    <geom name="table" type="box" size="0.3 0.3 0.01" pos="0 0 -0.01"/>
    <geom name="hidden" type="sphere" size="0.5" group="3"/>
    <body name="cube" pos="0.1 0 0.05">
      <freejoint/>
      <geom type="box" size="0.02 0.02 0.02" rgba="0.8 0.2 0.2 1"/>
      <body name="handle" pos="0 0 0.03"><geom type="capsule" size="0.005 0.01"/></body>
    </body>
    <body name="palm" pos="0 0 0.2">
      <geom type="sphere" size="0.01"/>
      <geom type="cylinder" size="0.01 0.02" pos="0 0 0.02" euler="90 0 0"/>
    </body>
    <body name="loose" pos="0 0.2 0">
      <freejoint/><geom type="ellipsoid" size="0.01 0.02 0.03"/>
    </body>
  </worldbody>
</mujoco>"""
"""A scene of primitives: a table, a cube (an object of `make_frames`) with a welded
capsule handle, the "palm" link, and a free body that no frame follows."""


def foxglove_schema_dir() -> Path | None:
    """../shared/foxglove-schemas next to the repository, or under $DEXFORCE_SHARED."""
    shared = os.environ.get("DEXFORCE_SHARED")
    root = Path(shared) if shared else Path(__file__).resolve().parents[2] / ".." / "shared"
    folder = root / "foxglove-schemas"
    return folder if folder.is_dir() else None


def make_frames(
    n: int,
    fingers: tuple[str, ...] = ("ff", "mf", "rf", "th"),
    *,
    targets: bool = True,
    operator: bool = False,
    objects: tuple[str, ...] = ("cube",),
    links: tuple[str, ...] = LINKS,
    image_every: int = 0,
    seed: int = 0,
    rate_hz: float = 30.0,
) -> list[Frame]:
    """`n` frames of full-precision random numbers (exact round trips are meaningful)."""
    rng = np.random.default_rng(seed)
    k = len(fingers)

    def pose():
        q = rng.normal(size=4)
        return rng.normal(size=3), q / np.linalg.norm(q)

    frames = []
    for i in range(n):
        image = None
        if image_every and i % image_every == 0:
            yy, xx = np.mgrid[0:24, 0:32]
            base = rng.integers(0, 128, size=3)
            image = (base + np.stack([4 * xx, 4 * yy, 2 * (xx + yy)], axis=-1)).astype(np.uint8)
        frames.append(
            Frame(
                t=i / rate_hz,
                x_o=rng.normal(size=(k, 3)),
                f=rng.normal(size=(k, 3)),
                moment=rng.normal(size=(k, 3)),
                contact=rng.random(k) > 0.5,
                q=rng.normal(size=16),
                qd=rng.normal(size=16),
                tau=rng.normal(size=16),
                targets=rng.normal(size=(k, 3)) if targets else None,
                operator=rng.normal(size=(k, 3)) if operator else None,
                objects={name: pose() for name in objects},
                links={name: pose() for name in links},
                image=image,
            )
        )
    return frames


def make_meta(fingers=("ff", "mf", "rf", "th"), stage="replay", **kw) -> RecordingMeta:
    return RecordingMeta(task="flip_box", seed=3, stage=stage, fingers=fingers, k_f=0.0045, **kw)


def write(path: Path, frames: list[Frame], meta: RecordingMeta | None = None, **kw) -> Path:
    """Write `frames` to `path` and finish; returns the path."""
    meta = meta or make_meta()
    kw.setdefault("scene_xml", SCENE_XML)
    with RecordingWriter(path, meta, joint_names=JOINTS, **kw) as writer:
        for frame in frames:
            writer.write(frame)
    return path


def demo_recording(tmp_path: Path) -> Path:
    """A 2 s replay: 4 fingers, targets, one object, 3 links, an image every 3rd frame."""
    return write(tmp_path / "demo.mcap", make_frames(60, image_every=3))
