"""Bad input gets a clear error naming the recordings, and nothing is left half-written."""

from __future__ import annotations

import json
import logging
import sys

import pytest
from export_helpers import TASK, write_replay

from dexforce_core.errors import ConfigError, MissingDependencyError, RecordingError
from dexforce_core.interop.export import export, select


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    for i in range(3):
        write_replay(root, f"rep-{i}", 30, seed=i, success="success" if i < 2 else "failure")
    write_replay(root, "kin-0", 30, stage="kinesthetic", targets=False, images=False)
    write_replay(root, "rep-noimg", 30, seed=7, images=False, success=None)
    write_replay(root, "cube-0", 30, task="slide_cube")
    return root


def _listing(folder):
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []


def test_select_uses_metadata_and_names_an_empty_filter(data):
    assert [p.stem for p in select(data, TASK, label="success")] == ["rep-0", "rep-1"]
    assert [p.stem for p in select(data, TASK, stage="kinesthetic")] == ["kin-0"]
    with pytest.raises(ConfigError, match="no recordings of task 'flip_box' with stage=rollout"):
        select(data, TASK, stage="rollout")
    with pytest.raises(ConfigError, match="unknown stage"):
        select(data, TASK, stage="stage3")


@pytest.mark.parametrize("fmt", ["lerobot", "zarr"])
def test_refusals_name_the_recordings_and_leave_no_folder(data, tmp_path, fmt):
    flip = data / TASK
    cases = [
        ([], "no recordings selected"),
        ([flip / "rep-0.mcap", data / "slide_cube/cube-0.mcap"], r"mixed tasks.*rep-0.*cube-0"),
        ([flip / "rep-0.mcap", flip / "rep-noimg.mcap"], r"without a wrist image.*rep-noimg"),
        ([flip / "kin-0.mcap"], r"without force-informed targets.*kin-0"),
    ]
    for paths, match in cases:
        with pytest.raises(ConfigError, match=match):
            export(fmt, paths, tmp_path / "out", images=match != "no recordings selected")
        assert _listing(tmp_path) == []  # no output folder, no temporary folder
    with pytest.raises(ConfigError, match="fps=7 does not divide"):
        export(fmt, [flip / "rep-0.mcap"], tmp_path / "out", fps=7)
    assert _listing(tmp_path) == []


def test_without_video_images_are_not_needed(data, tmp_path):
    paths = [data / TASK / "rep-0.mcap", data / TASK / "rep-noimg.mcap"]
    result = export("lerobot", paths, tmp_path / "ds", images=False)
    info = json.loads((tmp_path / "ds/meta/info.json").read_text())
    assert result["episodes"] == 2 and info["video_path"] is None
    assert "observation.images.wrist" not in info["features"]
    assert not (tmp_path / "ds/videos").exists()
    kin = export(
        "zarr", [data / TASK / "kin-0.mcap"], tmp_path / "k.zarr", action="observed", images=False
    )
    assert kin["episodes"] == 1


def test_an_existing_out_is_refused_unless_overwrite(data, tmp_path):
    paths = select(data, TASK, label="success")
    out = tmp_path / "ds"
    export("lerobot", paths, out)
    before = (out / "meta/info.json").read_text()
    with pytest.raises(ConfigError, match="exists; pass overwrite"):
        export("lerobot", paths[:1], out)
    assert (out / "meta/info.json").read_text() == before
    export("lerobot", paths[:1], out, overwrite=True)
    assert json.loads((out / "meta/info.json").read_text())["total_episodes"] == 1
    assert _listing(tmp_path) == ["ds"]  # the old export and the temp folder are gone


def test_a_failed_overwrite_keeps_the_old_export(data, tmp_path):
    paths = select(data, TASK, label="success")
    out = tmp_path / "ds"
    export("zarr", paths, out)
    before = sorted(p.relative_to(out) for p in out.rglob("*"))

    def interrupt(fraction, message):
        if fraction > 0.3:
            raise KeyboardInterrupt  # Ctrl-C in the middle of writing

    with pytest.raises(KeyboardInterrupt):
        export("zarr", paths + paths, out, overwrite=True, progress=interrupt)
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before
    assert _listing(tmp_path) == ["ds"]


def test_a_recording_failing_its_integrity_check_is_skipped_or_refused(data, tmp_path, caplog):
    broken = tmp_path / "flip_box" / "rep-broken.mcap"
    broken.parent.mkdir()
    raw = bytearray((data / TASK / "rep-1.mcap").read_bytes())
    raw[len(raw) // 2] ^= 0xFF  # one flipped byte
    broken.write_bytes(bytes(raw))
    paths = [data / TASK / "rep-0.mcap", broken]
    with pytest.raises(RecordingError, match=r"fail their integrity check.*rep-broken.*CRC"):
        export("lerobot", paths, tmp_path / "strict", strict=True)
    assert not (tmp_path / "strict").exists()
    with caplog.at_level(logging.WARNING):
        result = export("lerobot", paths, tmp_path / "ds")
    assert result["episodes"] == 1
    assert [s["recording"] for s in result["skipped"]] == [str(broken)]
    assert "rep-broken.mcap" in caplog.text
    provenance = json.loads((tmp_path / "ds/meta/dexforce.json").read_text())
    assert provenance["recordings"] == ["rep-0"]
    assert provenance["skipped"][0]["recording"] == "rep-broken.mcap"


def test_progress_is_monotone_and_reaches_one(data, tmp_path):
    seen = []
    paths = select(data, TASK, label="success")
    export("lerobot", paths, tmp_path / "ds", progress=lambda f, m: seen.append(f))
    assert seen == sorted(seen) and seen[-1] == 1.0 and len(seen) >= 4


def test_a_missing_export_extra_is_named(data, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # what a bare install looks like
    with pytest.raises(MissingDependencyError, match=r"dexforce-studio\[export\]"):
        export("lerobot", [data / TASK / "rep-0.mcap"], tmp_path / "ds")
    assert _listing(tmp_path) == []
