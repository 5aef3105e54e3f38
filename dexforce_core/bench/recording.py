"""Benchmark of `dexforce_core.recording` on a synthetic recording (`run()` -> dict).

The recording: `minutes` of 30 Hz frames of a replay with 4 fingers, 16 joints, one
object and 17 hand links (/tf), no images. Reported: write throughput and per-frame
cost (wall and process CPU time: on a shared machine the wall time includes waiting for
a core) as a fraction of the 30 Hz loop budget (33.3 ms), time to open and load every
array, p95 of 200 random `frame_at` seeks, salvage of the file cut in the middle of its
messages, and (on a separate recording of up to 20 s with 128x128 images) `image_at`
latency. Times are in ms unless the key ends in `_s`.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from dexforce_core.recording import Frame, RecordingMeta, RecordingReader, RecordingWriter, salvage
from dexforce_core.recording.array_cache import ATTACHMENT_NAME

RATE_HZ = 30.0
FINGERS = ("ff", "mf", "rf", "th")
JOINT_NAMES = tuple(f"{f}j{i}" for f in FINGERS for i in range(4))
LINK_NAMES = ("palm",) + tuple(
    f"{f}_{p}" for f in FINGERS for p in ("base", "proximal", "medial", "distal")
)


def synthetic_frames(
    n_frames: int, *, seed: int = 0, image_hw: int | None = None
) -> Iterator[Frame]:
    """Smooth synthetic frames at 30 Hz (4 fingers, 16 joints, a "cube", 17 links, targets)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / RATE_HZ
    phase = rng.uniform(0, 2 * np.pi, size=(4, 3))
    wave = np.sin(2 * np.pi * 0.5 * t[:, None, None] + phase)  # (T, 4, 3)
    x_o = np.array([0.1, 0.0, 0.1]) + 0.02 * wave
    f = 1.5 * np.maximum(wave, 0.0) + 0.01 * rng.standard_normal(wave.shape)
    q = 0.5 * np.sin(t[:, None] + np.arange(16))
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    yy, xx = np.mgrid[0 : image_hw or 1, 0 : image_hw or 1]
    for i in range(n_frames):
        image = None
        if image_hw:  # a gradient that scrolls: compresses like a camera image, not like noise
            image = np.stack([(xx + i) % 256, yy % 256, np.full_like(xx, 128)], axis=-1)
            image = image.astype(np.uint8)
        yield Frame(
            t=float(t[i]),
            x_o=x_o[i],
            f=f[i],
            moment=0.01 * f[i],
            contact=np.linalg.norm(f[i], axis=1) > 0.55,
            q=q[i],
            qd=np.cos(t[i] + np.arange(16)),
            tau=0.1 * q[i],
            targets=x_o[i] + 0.0045 * f[i],
            objects={"cube": (np.array([0.1, 0.0, 0.05 + 0.01 * np.sin(t[i])]), quat)},
            links={name: (x_o[i, k % 4] + 0.001 * k, quat) for k, name in enumerate(LINK_NAMES)},
            image=image,
        )


def _meta(seed: int = 0) -> RecordingMeta:
    return RecordingMeta(task="bench", seed=seed, stage="replay", fingers=FINGERS, k_f=0.0045)


def _write(
    path: Path, n_frames: int, image_hw: int | None = None
) -> tuple[np.ndarray, np.ndarray, RecordingWriter]:
    """Write the synthetic recording; returns (wall, CPU) seconds of each `write`, writer."""
    wall, cpu = np.empty(n_frames), np.empty(n_frames)
    writer = RecordingWriter(path, _meta(), joint_names=JOINT_NAMES, scene_xml="<mujoco/>")
    for i, frame in enumerate(synthetic_frames(n_frames, image_hw=image_hw)):
        t0, c0 = time.perf_counter(), time.process_time()
        writer.write(frame)
        wall[i], cpu[i] = time.perf_counter() - t0, time.process_time() - c0
    return wall, cpu, writer


def _seeks(path: Path, n: int, rng: np.random.Generator) -> dict:
    with RecordingReader(path) as rec:
        t0 = time.perf_counter()
        rec.frame_at(0.0)
        first = time.perf_counter() - t0
        lat = []
        for t in rng.uniform(0.0, rec.duration, size=n):
            t0 = time.perf_counter()
            rec.frame_at(float(t))
            lat.append(time.perf_counter() - t0)
    return {
        "first_ms": 1e3 * first,
        "p50_ms": 1e3 * np.median(lat),
        "p95_ms": 1e3 * np.percentile(lat, 95),
    }


def run(minutes: float = 5.0, quick: bool = False) -> dict:
    """Run the benchmark on `minutes` of synthetic frames (0.5 when `quick`); returns a
    flat dict of numbers."""
    minutes = 0.5 if quick else minutes
    n_frames = max(int(minutes * 60 * RATE_HZ), 10)
    rng = np.random.default_rng(0)
    work = Path(tempfile.mkdtemp(prefix="dexforce-bench-recording-"))
    try:
        path = work / "bench.mcap"
        times, cpu, writer = _write(path, n_frames)
        t0 = time.perf_counter()
        writer.finish()
        finish_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        with RecordingReader(path) as rec:
            open_ms = 1e3 * (time.perf_counter() - t0)
            rec.arrays()
        load_ms = 1e3 * (time.perf_counter() - t0)
        seeks = _seeks(path, 200, rng)
        cut = work / "cut.mcap.partial"
        cut.write_bytes(path.read_bytes()[: _messages_end(path) // 2])
        t0 = time.perf_counter()
        salvaged = salvage(cut)
        salvage_s = time.perf_counter() - t0
        with RecordingReader(salvaged) as rec:
            salvaged_frames = len(rec.times)
        images = _image_bench(work, rng, seconds=min(20.0, minutes * 60))
        budget = 1.0 / RATE_HZ
        return {
            "frames": n_frames,
            "minutes": n_frames / RATE_HZ / 60,
            "file_mb": path.stat().st_size / 1e6,
            "write_frames_per_s": n_frames / times.sum(),
            "write_mean_ms": 1e3 * times.mean(),
            "write_p99_ms": 1e3 * np.percentile(times, 99),
            "write_max_ms": 1e3 * times.max(),
            "write_cpu_mean_ms": 1e3 * cpu.mean(),
            "overhead_fraction_of_30hz_budget": times.mean() / budget,
            "overhead_cpu_fraction_of_30hz_budget": cpu.mean() / budget,
            "finish_s": finish_s,
            "open_ms": open_ms,
            "load_all_arrays_ms": load_ms,
            "seek_first_ms": seeks["first_ms"],
            "seek_p50_ms": seeks["p50_ms"],
            "seek_p95_ms": seeks["p95_ms"],
            "salvage_half_s": salvage_s,
            "salvage_half_frames": salvaged_frames,
            **images,
        }
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _messages_end(path: Path) -> int:
    """File offset where the messages end (the arrays attachment written by `finish`)."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    indexes = summary.attachment_indexes if summary is not None else []
    return min(i.offset for i in indexes if i.name == ATTACHMENT_NAME)


def _image_bench(work: Path, rng: np.random.Generator, seconds: float = 20.0) -> dict:
    path = work / "images.mcap"
    times, _, writer = _write(path, max(int(seconds * RATE_HZ), 2), image_hw=128)
    writer.finish()
    with RecordingReader(path) as rec:
        lat = []
        for t in rng.uniform(0.0, rec.duration, size=100):
            t0 = time.perf_counter()
            rec.image_at(float(t))
            lat.append(time.perf_counter() - t0)
    return {
        "images_write_mean_ms": 1e3 * times.mean(),
        "image_at_p95_ms": 1e3 * np.percentile(lat, 95),
    }
