"""A LeRobot v3.0 export, read back the way LeRobot 0.6.1's reader reads it.

LeRobot itself needs Python >= 3.12 and torch < 2.12, so it cannot run here: these tests
read the files with pyarrow and PyAV as `lerobot.datasets` does (`load_nested_dataset`,
`DatasetReader._get_query_indices`, `decode_video_frames_pyav`); `make lerobot-check`
loads an export with LeRobot itself.
"""

from __future__ import annotations

import json

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from export_helpers import FINGERS, TASK, write_replay

from dexforce_core.hand import JOINT_NAMES
from dexforce_core.interop.export import export, task_text
from dexforce_core.interop.stats import QUANTILE_KEYS, QUANTILES
from dexforce_core.recording import RecordingReader

FPS = 10
LENGTHS_30HZ = (31, 45, 38)  # frames; at 10 Hz: 11, 15, 13
VIDEO = "observation.images.wrist"


@pytest.fixture(scope="module")
def export_dir(tmp_path_factory):
    data = tmp_path_factory.mktemp("data")
    paths = [write_replay(data, f"rep-{i}", n, seed=i) for i, n in enumerate(LENGTHS_30HZ)]
    out = tmp_path_factory.mktemp("out") / "ds"
    result = export("lerobot", paths, out, fps=FPS)
    return out, paths, result


def _data(out) -> pa.Table:
    return pq.read_table(out / "data/chunk-000/file-000.parquet")


def _episodes(out) -> list[dict]:
    return pq.read_table(out / "meta/episodes/chunk-000/file-000.parquet").to_pylist()


def _source_state(path, stride=3) -> np.ndarray:
    """The documented state, straight from the recording: x_o, f, moment per finger, q."""
    with RecordingReader(path) as rec:
        a = {k: v[::stride] for k, v in rec.arrays().items()}
    n = len(a["t"])
    parts = [a[k].reshape(n, -1) for k in ("x_o", "f", "moment")] + [a["q"]]
    return np.concatenate(parts, axis=1).astype(np.float32)


def test_info_json_describes_the_files(export_dir):
    out, _, result = export_dir
    info = json.loads((out / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == FPS
    assert isinstance(info["fps"], int)
    assert info["total_episodes"] == 3 and info["total_tasks"] == 1
    assert info["total_frames"] == result["frames"] == 11 + 15 + 13 == _data(out).num_rows
    assert info["splits"] == {"train": "0:3"}
    assert (info["chunks_size"], info["data_files_size_in_mb"]) == (1000, 100)
    assert info["video_files_size_in_mb"] == 200 and info["robot_type"]
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"].format(video_key=VIDEO, chunk_index=0, file_index=0) == (
        f"videos/{VIDEO}/chunk-000/file-000.mp4"
    )
    features = info["features"]
    assert list(features)[-5:] == [
        "timestamp",
        "frame_index",
        "episode_index",
        "index",
        "task_index",
    ]
    state, action = features["observation.state"], features["action"]
    assert state["shape"] == [len(state["names"])] == [3 * 3 * len(FINGERS) + 16]
    assert state["names"][:3] == ["ff.x_o.x", "ff.x_o.y", "ff.x_o.z"]
    assert state["names"][-16:] == list(JOINT_NAMES)
    assert action["names"] == [f"{f}.x_f.{a}" for f in FINGERS for a in "xyz"]
    video = features[VIDEO]
    assert video["dtype"] == "video" and video["shape"] == [48, 64, 3]
    assert video["names"] == ["height", "width", "channels"]
    with av.open(str(out / f"videos/{VIDEO}/chunk-000/file-000.mp4")) as container:
        stream = container.streams.video[0]
        assert video["info"]["video.codec"] == stream.codec.canonical_name == "av1"
        assert video["info"]["video.pix_fmt"] == stream.pix_fmt == "yuv420p"
    assert video["info"]["video.fps"] == FPS and video["info"]["has_audio"] is False


def test_parquet_schemas_are_lerobots(export_dir):
    out, _, _ = export_dir
    schema = _data(out).schema
    n_state = 3 * 3 * len(FINGERS) + 16
    assert schema.names == [
        "observation.state", "action", "timestamp", "frame_index", "episode_index", "index",
        "task_index",
    ]  # fmt: skip
    assert schema.field("observation.state").type == pa.list_(pa.float32(), n_state)
    assert schema.field("action").type == pa.list_(pa.float32(), 3 * len(FINGERS))
    assert schema.field("timestamp").type == pa.float32()
    assert all(schema.field(k).type == pa.int64() for k in schema.names[3:])
    episodes = pq.read_table(out / "meta/episodes/chunk-000/file-000.parquet").schema
    for name, kind in [
        ("episode_index", pa.int64()), ("tasks", pa.list_(pa.string())), ("length", pa.int64()),
        ("data/chunk_index", pa.int64()), ("data/file_index", pa.int64()),
        ("dataset_from_index", pa.int64()), ("dataset_to_index", pa.int64()),
        (f"videos/{VIDEO}/chunk_index", pa.int64()), (f"videos/{VIDEO}/file_index", pa.int64()),
        (f"videos/{VIDEO}/from_timestamp", pa.float64()),
        (f"videos/{VIDEO}/to_timestamp", pa.float64()),
        ("stats/action/mean", pa.list_(pa.float64())), ("stats/action/count", pa.list_(pa.int64())),
        (f"stats/{VIDEO}/mean", pa.list_(pa.list_(pa.list_(pa.float64())))),
    ]:  # fmt: skip
        assert episodes.field(name).type == kind, name


def test_the_tasks_index_is_named_task(export_dir):
    out, _, _ = export_dir
    table = pq.read_table(out / "meta/tasks.parquet")
    pandas_meta = json.loads(table.schema.metadata[b"pandas"])
    assert pandas_meta["index_columns"] == ["task"]  # pandas rebuilds the index from it
    assert table.column("task").to_pylist() == [task_text(TASK)]
    assert table.column("task_index").to_pylist() == [0]
    assert task_text(TASK).startswith("Press on a standing box")


def test_index_is_row_order_and_episode_ranges_match_the_data(export_dir):
    out, _, _ = export_dir
    data = _data(out).to_pydict()
    n = len(data["index"])
    assert data["index"] == list(range(n))
    for ep in _episodes(out):
        lo, hi = ep["dataset_from_index"], ep["dataset_to_index"]
        assert hi - lo == ep["length"]
        assert set(data["episode_index"][lo:hi]) == {ep["episode_index"]}
        assert data["frame_index"][lo:hi] == list(range(ep["length"]))
        np.testing.assert_array_equal(
            np.array(data["timestamp"][lo:hi], np.float32),
            (np.arange(ep["length"]) / FPS).astype(np.float32),
        )
    assert [e["length"] for e in _episodes(out)] == [11, 15, 13]
    assert _episodes(out)[-1]["dataset_to_index"] == n


def test_state_and_action_are_the_recordings_float32_values(export_dir):
    out, paths, _ = export_dir
    data = _data(out)
    for ep, path in zip(_episodes(out), paths, strict=True):
        lo, hi = ep["dataset_from_index"], ep["dataset_to_index"]
        state = np.array(data.column("observation.state").to_pylist()[lo:hi], np.float32)
        np.testing.assert_array_equal(state, _source_state(path))
        with RecordingReader(path) as rec:
            targets = rec.arrays()["targets"][::3].reshape(hi - lo, -1).astype(np.float32)
        action = np.array(data.column("action").to_pylist()[lo:hi], np.float32)
        np.testing.assert_array_equal(action, targets)


def _decode_at(video_path, timestamps, tolerance_s=1e-4) -> list[np.ndarray]:
    """LeRobot's PyAV decoding: seek before the first timestamp, decode forward, take the
    frame whose pts is within `tolerance_s` of each timestamp."""
    frames: dict[float, np.ndarray] = {}
    with av.open(str(video_path)) as container:
        stream = container.streams.video[0]
        container.seek(round(min(timestamps) / stream.time_base) - 1, stream=stream, backward=True)
        for frame in container.decode(stream):
            ts = float(frame.pts * stream.time_base)
            frames[ts] = frame.to_ndarray(format="rgb24")
            if ts >= max(timestamps):
                break
    out = []
    for query in timestamps:
        best = min(frames, key=lambda ts: abs(ts - query))
        assert abs(best - query) < tolerance_s, (query, best)
        out.append(frames[best])
    return out


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(float) - b.astype(float)) ** 2)
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


def test_video_frame_at_from_timestamp_plus_timestamp_is_the_source_image(export_dir):
    out, paths, _ = export_dir
    video = out / f"videos/{VIDEO}/chunk-000/file-000.mp4"
    for ep, path in zip(_episodes(out), paths, strict=True):
        from_ts = ep[f"videos/{VIDEO}/from_timestamp"]
        assert from_ts == pytest.approx(ep["dataset_from_index"] / FPS, abs=1e-9)
        assert ep[f"videos/{VIDEO}/to_timestamp"] == pytest.approx(from_ts + ep["length"] / FPS)
        frame_index = [0, ep["length"] // 2, ep["length"] - 1]
        decoded = _decode_at(video, [from_ts + i / FPS for i in frame_index])
        with RecordingReader(path) as rec:
            for i, image in zip(frame_index, decoded, strict=True):
                assert _psnr(image, rec.image_at(3 * i / 30)) >= 30.0


def test_stats_agree_with_the_data(export_dir):
    out, paths, _ = export_dir
    stats = json.loads((out / "meta/stats.json").read_text())
    data = _data(out)
    for key in ("observation.state", "action", "timestamp", "index", "episode_index"):
        values = np.array(data.column(key).to_pylist(), np.float64).reshape(data.num_rows, -1)
        s = stats[key]
        np.testing.assert_allclose(s["min"], values.min(0), rtol=1e-6)
        np.testing.assert_allclose(s["max"], values.max(0), rtol=1e-6)
        np.testing.assert_allclose(s["mean"], values.mean(0), rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(s["std"], values.std(0), rtol=1e-6, atol=1e-9)
        assert s["count"] == [data.num_rows]
        for q, name in zip(QUANTILES, QUANTILE_KEYS, strict=True):
            np.testing.assert_allclose(s[name], np.quantile(values, q, axis=0), rtol=1e-6)
    images = []
    for path in paths:
        with RecordingReader(path) as rec:
            images.append(rec.images_at(rec.times[::3])[0])
    pixels = np.concatenate(images).reshape(-1, 3) / 255.0
    s = {k: np.array(v) for k, v in stats[VIDEO].items()}
    assert s["mean"].shape == (3, 1, 1) and s["count"].tolist() == [data.num_rows]
    np.testing.assert_allclose(s["mean"].ravel(), pixels.mean(0), rtol=1e-9)
    np.testing.assert_allclose(s["std"].ravel(), pixels.std(0), rtol=1e-9)
    np.testing.assert_allclose(s["min"].ravel(), pixels.min(0))
    for q, name in zip(QUANTILES, QUANTILE_KEYS, strict=True):
        np.testing.assert_allclose(s[name].ravel(), np.quantile(pixels, q, axis=0), rtol=1e-9)
    per_episode = _episodes(out)[1]
    assert per_episode["stats/action/count"] == [15]


def test_a_delta_timestamps_window_at_an_episodes_end_is_padded(export_dir):
    """LeRobot's window rule: query indices clamped to [from, to - 1], `_is_pad` where
    the index left the episode; the window never reaches into the next episode."""
    out, _, _ = export_dir
    action = np.array(_data(out).column("action").to_pylist(), np.float32)
    ep = _episodes(out)[0]
    lo, hi = ep["dataset_from_index"], ep["dataset_to_index"]
    deltas = [round(d * FPS) for d in np.arange(16) / FPS]  # action horizon 16
    last = hi - 1
    query = [max(lo, min(hi - 1, last + d)) for d in deltas]
    is_pad = [not lo <= last + d < hi for d in deltas]
    window = action[query]
    assert is_pad == [False] + [True] * 15
    np.testing.assert_array_equal(window, np.repeat(action[last : last + 1], 16, axis=0))
    assert not np.array_equal(action[hi], action[last])  # the next episode is different
