"""`make lerobot-check`, step 2 (a Python 3.12 venv with lerobot[dataset]==0.6.1): LeRobot
loads the exports offline and must read back what the recordings hold.

For each export made by make_export.py: `LeRobotDataset(repo_id, root=DIR)` with
HF_HUB_OFFLINE=1; `len(ds)`; `ds[i]["observation.state"]` equal to the source float32
values for every frame; images (3, H, W) float in [0, 1], PSNR >= 30 dB against the
source image; the task string; action windows with `delta_timestamps` (horizon 16) padded
at an episode's end and an observation window padded at its start; a DataLoader batch.
Prints one JSON line per export and exits non-zero on the first mismatch.

Usage: HF_HUB_OFFLINE=1 python tools/lerobot_check/check.py OUT_DIR
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

NAMES = ("av1_30", "h264_10")
VIDEO = "observation.images.wrist"


def check(out: Path, name: str) -> dict:
    exp = dict(np.load(out / f"{name}.expected.npz"))
    meta = json.loads((out / f"{name}.expected.json").read_text())
    fps = meta["fps"]
    # torchcodec needs the system's FFmpeg libraries; PyAV carries its own.
    ds = LeRobotDataset(f"dexforce/{name}", root=out / name, video_backend="pyav")
    assert len(ds) == meta["frames"] == len(exp["state"]), (len(ds), meta["frames"])
    assert ds.fps == fps and ds.num_episodes == len(exp["lengths"])
    for i in range(len(ds)):
        state = ds.hf_dataset[i]["observation.state"].numpy()
        np.testing.assert_array_equal(state, exp["state"][i], err_msg=f"state of frame {i}")
    psnr = []
    for i, source in zip(exp["image_index"], exp["images"], strict=True):
        item = ds[int(i)]
        np.testing.assert_array_equal(item["observation.state"].numpy(), exp["state"][i])
        np.testing.assert_array_equal(item["action"].numpy(), exp["action"][i])
        image = item[VIDEO]
        assert tuple(image.shape) == (3, *source.shape[:2]) and image.dtype == torch.float32
        assert float(image.min()) >= 0.0 and float(image.max()) <= 1.0
        decoded = (image.permute(1, 2, 0).numpy() * 255.0).round()
        mse = float(np.mean((decoded - source.astype(np.float64)) ** 2))
        psnr.append(10 * np.log10(255.0**2 / max(mse, 1e-12)))
        assert item["task"] == meta["task"], item["task"]
    assert min(psnr) >= 30.0, psnr
    windows = windows_check(out, name, fps, exp)
    loader = torch.utils.data.DataLoader(ds, batch_size=8, shuffle=False)
    batch = next(iter(loader))
    assert tuple(batch[VIDEO].shape)[:2] == (8, 3) and len(batch["task"]) == 8
    stats = ds.meta.stats[VIDEO]["mean"]
    assert stats.shape == (3, 1, 1), stats.shape
    return {
        "export": name,
        "len": len(ds),
        "episodes": ds.num_episodes,
        "fps": fps,
        "state_frames_equal": len(ds),
        "image_shape": list(image.shape),
        "min_psnr_db": round(min(psnr), 2),
        "task": item["task"],
        **windows,
    }


def windows_check(out: Path, name: str, fps: int, exp: dict) -> dict:
    horizon = 16
    deltas = {"action": [k / fps for k in range(horizon)], "observation.state": [-1 / fps, 0.0]}
    ds = LeRobotDataset(
        f"dexforce/{name}", root=out / name, delta_timestamps=deltas, video_backend="pyav"
    )
    end = int(exp["lengths"][0]) - 1  # the first episode's last frame
    item = ds[end]
    pad = item["action_is_pad"].tolist()
    assert pad == [False] + [True] * (horizon - 1), pad
    action = item["action"].numpy()
    assert action.shape == (horizon, exp["action"].shape[1])
    np.testing.assert_array_equal(action, np.repeat(exp["action"][end : end + 1], horizon, 0))
    first = ds[end + 1]  # the second episode's first frame: the state window pads before
    assert first["observation.state_is_pad"].tolist() == [True, False]
    np.testing.assert_array_equal(first["observation.state"][0].numpy(), exp["state"][end + 1])
    middle = ds[end // 2]
    assert not bool(middle["action_is_pad"][: horizon // 2].any())
    np.testing.assert_array_equal(
        middle["action"].numpy()[:4], exp["action"][end // 2 : end // 2 + 4]
    )
    return {"action_window_at_end_pad": pad, "state_window_at_start_pad": [True, False]}


def main(out: Path) -> None:
    for name in NAMES:
        print(json.dumps(check(out, name)), flush=True)
    print("lerobot-check: OK")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
