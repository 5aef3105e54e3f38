"""`make lerobot-check`, step 1 (the project's Python): real Stage-2 data, exported, and the
values LeRobot must read back.

Collects two scripted slide_cube demos, replays them with 128x128 wrist images (real
Stage-2 recordings), exports them twice (LeRobot AV1 at 30 fps and h264 at 10 fps) and
writes `expected.npz` + `expected.json` beside the exports: the float32 state and action
of every frame computed straight from the recordings' arrays (not through the
exporter), some source images, the episode lengths and the task string.

Usage: python tools/lerobot_check/make_export.py OUT_DIR
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from dexforce_core.interop.export import export, task_text
from dexforce_core.pipeline import collect, replay
from dexforce_core.recording import RecordingReader

TASK = "slide_cube"
EXPORTS = {
    "av1_30": {"fps": 30, "video_codec": "av1"},
    "h264_10": {"fps": 10, "video_codec": "h264"},
}


def expected(paths: list[Path], fps: int) -> tuple[dict[str, np.ndarray], dict]:
    stride = 30 // fps
    states, actions, lengths, images, image_index = [], [], [], [], []
    start = 0
    for path in paths:
        with RecordingReader(path) as rec:
            a = {k: v[::stride] for k, v in rec.arrays().items()}
            n = len(a["t"])
            parts = [a[k].reshape(n, -1) for k in ("x_o", "f", "moment")] + [a["q"]]
            states.append(np.concatenate(parts, axis=1).astype(np.float32))
            actions.append(a["targets"].reshape(n, -1).astype(np.float32))
            for i in (0, n // 2, n - 1):
                images.append(rec.image_at(float(a["t"][i])))
                image_index.append(start + i)
        lengths.append(n)
        start += n
    arrays = {
        "state": np.concatenate(states),
        "action": np.concatenate(actions),
        "images": np.stack(images),
        "image_index": np.array(image_index),
        "lengths": np.array(lengths),
    }
    return arrays, {"fps": fps, "task": task_text(TASK), "frames": start}


def main(out: Path) -> None:
    data = out / "recordings"
    demos = collect(TASK, 2, 0, data)["recordings"]
    paths = [Path(replay(d, data, images=True)["recording"]) for d in demos]
    for name, kw in EXPORTS.items():
        result = export("lerobot", paths, out / name, **kw)
        arrays, meta = expected(paths, kw["fps"])
        np.savez(out / f"{name}.expected.npz", **arrays)
        (out / f"{name}.expected.json").write_text(json.dumps(meta))
        print(json.dumps({name: {k: str(v) for k, v in result.items()}}))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
