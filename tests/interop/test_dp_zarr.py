"""A Diffusion Policy zarr export: ReplayBuffer's layout in zarr format 2, values as recorded."""

from __future__ import annotations

import json

import numpy as np
import pytest
import zarr
from export_helpers import FINGERS, write_replay

from dexforce_core.interop.export import export
from dexforce_core.recording import RecordingReader

LENGTHS = (31, 45, 38)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    data = tmp_path_factory.mktemp("data")
    paths = [write_replay(data, f"rep-{i}", n, seed=i) for i, n in enumerate(LENGTHS)]
    out = tmp_path_factory.mktemp("out") / "dp.zarr"
    export("zarr", paths, out, fps=30)
    return out, paths


def test_replay_buffer_layout_in_zarr_format_2(exported):
    out, _ = exported
    assert json.loads((out / ".zgroup").read_text()) == {"zarr_format": 2}
    root = zarr.open_group(str(out), mode="r")
    assert set(root.group_keys()) == {"data", "meta"}
    ends = root["meta/episode_ends"]
    assert ends.dtype == np.int64 and ends[:].tolist() == list(np.cumsum(LENGTHS))
    n, k = sum(LENGTHS), len(FINGERS)
    shapes = {
        "action": (n, 3 * k),
        "state": (n, 9 * k + 16),
        "x_o": (n, k, 3),
        "f": (n, k, 3),
        "timestamp": (n,),
        "img": (n, 48, 64, 3),
    }
    assert {key: root[f"data/{key}"].shape for key in root["data"].array_keys()} == shapes
    for key in shapes:
        meta = json.loads((out / "data" / key / ".zarray").read_text())
        assert meta["zarr_format"] == 2 and meta["shape"][0] == n
        assert meta["chunks"][1:] == meta["shape"][1:]  # chunked along time only
        assert meta["compressor"] == {
            "id": "blosc", "cname": "lz4", "clevel": 5, "shuffle": 0, "blocksize": 0,
        }  # fmt: skip
        assert meta["dtype"] == ("|u1" if key == "img" else "<f4")


def test_episodes_hold_the_recordings_values(exported):
    out, paths = exported
    root = zarr.open_group(str(out), mode="r")
    ends = root["meta/episode_ends"][:]
    starts = np.concatenate([[0], ends[:-1]])
    for lo, hi, path in zip(starts, ends, paths, strict=True):
        with RecordingReader(path) as rec:
            a = rec.arrays()
            images, _ = rec.images_at(a["t"])
        np.testing.assert_array_equal(root["data/x_o"][lo:hi], a["x_o"].astype(np.float32))
        np.testing.assert_array_equal(root["data/f"][lo:hi], a["f"].astype(np.float32))
        targets = a["targets"].reshape(hi - lo, -1).astype(np.float32)
        np.testing.assert_array_equal(root["data/action"][lo:hi], targets)
        np.testing.assert_array_equal(root["data/state"][lo:hi, -16:], a["q"].astype(np.float32))
        np.testing.assert_array_equal(root["data/img"][lo:hi], images)  # PNG: lossless
        np.testing.assert_allclose(
            root["data/timestamp"][lo:hi], np.arange(hi - lo) / 30, atol=1e-6
        )
    assert root.attrs["recordings"] == ["rep-0", "rep-1", "rep-2"]


def test_observed_actions_at_10_hz_without_images(tmp_path, exported):
    _, paths = exported
    out = tmp_path / "obs.zarr"
    result = export("zarr", paths[:1], out, fps=10, action="observed", images=False)
    root = zarr.open_group(str(out), mode="r")
    assert "img" not in root["data"] and result["frames"] == 11
    with RecordingReader(paths[0]) as rec:
        x_o = rec.arrays()["x_o"][::3].astype(np.float32).reshape(11, -1)
    np.testing.assert_array_equal(root["data/action"][:], np.concatenate([x_o[1:], x_o[-1:]]))
