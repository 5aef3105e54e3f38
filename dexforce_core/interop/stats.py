"""Feature statistics as LeRobot stores them: min, max, mean, std, count and quantiles.

LeRobot (`compute_stats.py`) keeps per feature `min`, `max`, `mean`, `std` (population),
`count` (shape (1,)) and the quantiles `q01 q10 q50 q90 q99`; it approximates quantiles
with histograms over sampled frames. Here they are exact: vectors use `np.quantile`
(linear interpolation) over every frame, and images a 256-bin histogram per channel of
every pixel of every frame, which gives the same order statistics exactly. Image stats
have shape (3, 1, 1) on the [0, 1] scale; their count is the number of images.
"""

from __future__ import annotations

import numpy as np

QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_KEYS = ("q01", "q10", "q50", "q90", "q99")
STAT_KEYS = ("min", "max", "mean", "std", "count", *QUANTILE_KEYS)

Stats = dict[str, np.ndarray]


def vector_stats(values: np.ndarray) -> Stats:
    """Stats of `values` (N,) or (N, D) over N frames; each stat (D,), or (1,) for (N,)."""
    a = np.asarray(values, dtype=np.float64)
    a = a.reshape(len(a), -1)
    out = {
        "min": a.min(axis=0),
        "max": a.max(axis=0),
        "mean": a.mean(axis=0),
        "std": a.std(axis=0),
        "count": np.array([len(a)]),
    }
    for key, q in zip(QUANTILE_KEYS, np.quantile(a, QUANTILES, axis=0), strict=True):
        out[key] = q
    return out


class PixelHistogram:
    """Counts of each uint8 value per RGB channel, accumulated over images."""

    def __init__(self) -> None:
        self.counts = np.zeros((3, 256), dtype=np.int64)
        self.images = 0

    def add(self, images: np.ndarray) -> None:
        """Count the pixels of `images` (T, H, W, 3) uint8."""
        for c in range(3):
            self.counts[c] += np.bincount(images[..., c].ravel(), minlength=256)
        self.images += len(images)

    def merge(self, other: PixelHistogram) -> None:
        self.counts += other.counts
        self.images += other.images

    def stats(self) -> Stats:
        """The stats of every counted pixel, each (3, 1, 1) on [0, 1]; count (1,) images."""
        values = np.arange(256, dtype=np.float64)
        n = self.counts.sum(axis=1)
        mean = (self.counts * values).sum(axis=1) / n
        var = (self.counts * (values[None, :] - mean[:, None]) ** 2).sum(axis=1) / n
        cumulative = np.cumsum(self.counts, axis=1)
        per_channel = {
            "min": np.array([values[c > 0][0] for c in self.counts]),
            "max": np.array([values[c > 0][-1] for c in self.counts]),
            "mean": mean,
            "std": np.sqrt(var),
        }
        for key, q in zip(QUANTILE_KEYS, QUANTILES, strict=True):
            per_channel[key] = np.array(
                [_quantile(cumulative[c], n[c], q) for c in range(3)], dtype=np.float64
            )
        out = {k: (v / 255.0).reshape(3, 1, 1) for k, v in per_channel.items()}
        out["count"] = np.array([self.images])
        return out


def _quantile(cumulative: np.ndarray, n: int, q: float) -> float:
    """`np.quantile(values, q)` (linear) of the n values whose histogram over 0..255
    has running sum `cumulative`."""
    h = q * (n - 1)
    lo, hi = int(np.floor(h)), int(np.ceil(h))
    v_lo = float(np.searchsorted(cumulative, lo, side="right"))  # the lo-th smallest value
    v_hi = float(np.searchsorted(cumulative, hi, side="right"))
    return v_lo + (h - lo) * (v_hi - v_lo)


def as_json(stats: dict[str, Stats]) -> dict[str, dict[str, list]]:
    """`{feature: {stat: nested lists}}` for stats.json."""
    return {feature: {k: v.tolist() for k, v in s.items()} for feature, s in stats.items()}
