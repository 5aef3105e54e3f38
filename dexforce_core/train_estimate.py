"""How long a training run will take, before it starts (the Train tab's estimate).

`train_seconds` = optimisation steps x batch / the measured samples per second of the
model size and observation kind (`SAMPLES_PER_S`, from
`benchmarks/bench_train_estimate.py` on a 2-core CPU), plus the dataset's loading time.
Window counts follow the dataset's defaults (`DatasetCfg`: stride 3, horizon 16, one
frame padded before and seven after; a test checks them against `EpisodeDataset`).
No torch here: the studio computes it as the form changes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from dexforce_core.kinds import ModelSize
from dexforce_core.validate import check_int

BATCH = 64
STRIDE, HORIZON, PAD_BEFORE, PAD_AFTER = 3, 16, 1, 7
SAMPLES_PER_S: dict[tuple[ModelSize, str], float] = {
    ("tiny", "state"): 130.0,
    ("small", "state"): 78.0,
    ("paper", "state"): 3.5,
    ("tiny", "image"): 7.4,
    ("small", "image"): 1.4,
    ("paper", "image"): 0.9,
}
"""Training samples/s at batch 64 by (size, "state" | "image"), one torch thread,
measured by the benchmark on the shared 2-core machine at load 4.6-7.8: an upper bound
of the time; an idle machine is up to ~3x faster (`dexforce bench learn`)."""
LOAD_S_PER_EPISODE = {"state": 0.05, "image": 0.5}
"""Reading one replay's arrays (and decoding its images) before the first step, s."""


def windows(n_frames: Sequence[int]) -> int:
    """Training windows of episodes with these 30 Hz frame counts."""
    total = 0
    for n in n_frames:
        length = math.ceil(check_int("frames", n, lo=0) / STRIDE)
        total += max(0, length - HORIZON + PAD_BEFORE + PAD_AFTER + 1)
    return total


def train_seconds(
    n_frames: Sequence[int], epochs: int, size: ModelSize, image: bool, batch: int = BATCH
) -> float:
    """Estimated wall time (s) of training on episodes of `n_frames` for `epochs`."""
    kind = "image" if image else "state"
    n_windows = windows(n_frames)
    steps = math.ceil(n_windows / batch) * epochs
    samples = steps * min(batch, max(n_windows, 1))
    return samples / SAMPLES_PER_S[(size, kind)] + LOAD_S_PER_EPISODE[kind] * len(n_frames)
