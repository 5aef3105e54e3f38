"""`dexforce export`: selection by metadata, a JSON summary, clear errors with exit code 2."""

from __future__ import annotations

import json

import pytest
import zarr
from export_helpers import TASK, write_replay

from dexforce_core.cli import main


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    for i in range(3):
        write_replay(root, f"rep-{i}", 30, seed=i, success="success" if i else "failure")
    return root


def _run(capsys, *argv) -> tuple[int, str, str]:
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_export_lerobot_of_the_successful_replays(data, tmp_path, capsys):
    out = tmp_path / "ds"
    code, stdout, _ = _run(
        capsys, "export", "lerobot", "--task", TASK, "--label", "success", "--fps", "10",
        "--video-codec", "h264", "--data-dir", str(data), "--out", str(out),
    )  # fmt: skip
    assert code == 0
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert summary["episodes"] == 2 and summary["fps"] == 10 and summary["out"] == str(out)
    info = json.loads((out / "meta/info.json").read_text())
    assert info["features"]["observation.images.wrist"]["info"]["video.codec"] == "h264"
    assert json.loads((out / "meta/dexforce.json").read_text())["recordings"] == ["rep-1", "rep-2"]


def test_export_zarr_of_named_recordings(data, tmp_path, capsys):
    out = tmp_path / "dp.zarr"
    argv = ["export", "zarr", "--task", TASK, "--data-dir", str(data), "--out", str(out)]
    code, _, _ = _run(capsys, *argv, "--recording", "rep-2", "--recording", "rep-0", "--no-video")
    assert code == 0
    root = zarr.open_group(str(out), mode="r")
    assert root.attrs["recordings"] == ["rep-2", "rep-0"] and "img" not in root["data"]
    code, _, err = _run(capsys, *argv, "--recording", "rep-9")
    assert code == 2 and "not among the selected recordings: rep-9" in err
    code, _, err = _run(capsys, *argv)
    assert code == 2 and "exists; pass overwrite" in err


def test_an_empty_selection_is_an_error_that_names_the_filter(data, tmp_path, capsys):
    code, _, err = _run(
        capsys, "export", "lerobot", "--task", TASK, "--stage", "rollout",
        "--data-dir", str(data), "--out", str(tmp_path / "ds"),
    )  # fmt: skip
    assert code == 2 and "no recordings of task 'flip_box' with stage=rollout" in err
    assert list(tmp_path.iterdir()) == []
