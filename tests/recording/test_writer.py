"""Writer input checks, abort and context-manager behaviour, chunking."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from mcap.reader import make_reader
from rec_helpers import JOINTS, make_frames, make_meta, write

from dexforce_core.errors import ConfigError, RecordingError
from dexforce_core.recording import RecordingMeta, RecordingReader, RecordingWriter, salvage
from dexforce_core.recording import topics as tp


def _writer(tmp_path, **kw):
    return RecordingWriter(tmp_path / "a.mcap", make_meta(), joint_names=JOINTS, **kw)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"x_o": np.zeros((3, 3))}, "x_o must have shape"),
        ({"q": np.zeros(15)}, "q must have shape"),
        ({"f": np.full((4, 3), np.nan)}, "NaN/Inf in f"),
        ({"contact": np.zeros(4)}, "contact must be booleans"),
        ({"targets": None}, "every frame must carry targets"),
        ({"operator": np.zeros((4, 3))}, "every frame must not carry operator"),
        ({"objects": {}}, "allowed: cube"),
        ({"links": {"palm": (np.zeros(3), np.zeros(3))}}, "links"),
        ({"image": np.zeros((4, 4), np.uint8)}, "image must be"),
        ({"t": 0.0}, "must be >= 0 and after"),
    ],
)
def test_bad_frames_raise_config_error(tmp_path, change, match):
    first, second = make_frames(2)
    with _writer(tmp_path) as writer:
        writer.write(first)
        with pytest.raises(ConfigError, match=match):
            writer.write(dataclasses.replace(second, **change))
        writer.write(second)  # a rejected frame leaves the writer usable


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"chunk_size": 10}, "chunk_size"),
        ({"flush_interval_s": 0.0}, "flush_interval_s"),
        ({"image_format": "gif"}, "allowed: jpeg, png"),
        ({"joint_names": ["a", "a"]}, "unique"),
    ],
)
def test_bad_writer_arguments(tmp_path, kw, match):
    kw = {"joint_names": JOINTS, **kw}
    with pytest.raises(ConfigError, match=match):
        RecordingWriter(tmp_path / "a.mcap", make_meta(), **kw)
    assert list(tmp_path.iterdir()) == []


def test_meta_validation_lists_allowed_values():
    with pytest.raises(ConfigError, match="allowed: kinesthetic, replay, rollout"):
        RecordingMeta(task="t", seed=0, stage="demo", fingers=("ff",))
    with pytest.raises(ConfigError, match="allowed: ff, mf, rf, th"):
        RecordingMeta(task="t", seed=0, stage="replay", fingers=("xx",))
    with pytest.raises(ConfigError, match="allowed: success, partial, failure"):
        RecordingMeta(task="t", seed=0, stage="replay", fingers=("ff",), success="yes")
    with pytest.raises(ConfigError, match="JSON"):
        RecordingMeta(task="t", seed=0, stage="replay", fingers=("ff",), extra={"x": object()})
    meta = make_meta(extra={"variant": "heavy"}, source_id="demo-1")
    assert RecordingMeta.from_record(meta.to_record()) == meta


def test_never_overwrites(tmp_path):
    path = write(tmp_path / "a.mcap", make_frames(3))
    with pytest.raises(ConfigError, match="never overwritten"):
        _writer(tmp_path)
    (tmp_path / "b.mcap.partial").write_bytes(b"x")
    with pytest.raises(ConfigError, match="salvage or delete"):
        RecordingWriter(tmp_path / "b.mcap", make_meta(), joint_names=JOINTS)
    assert path.exists()


def test_abort_deletes_and_exception_keeps_partial_for_salvage(tmp_path):
    writer = _writer(tmp_path)
    writer.write(make_frames(1)[0])
    writer.abort()
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RecordingError, match="finished or aborted"):
        writer.write(make_frames(1)[0])
    with pytest.raises(RuntimeError), _writer(tmp_path) as writer:
        for frame in make_frames(5):
            writer.write(frame)
        raise RuntimeError("sim diverged")
    partial = tmp_path / "a.mcap.partial"
    assert partial.exists() and not (tmp_path / "a.mcap").exists()
    with RecordingReader(salvage(partial)) as rec:
        assert len(rec.times) == 5 and rec.meta.extra["salvaged"] is True


def test_finish_needs_a_frame(tmp_path):
    writer = _writer(tmp_path)
    with pytest.raises(ConfigError, match="no frame"):
        writer.finish()
    writer.abort()


def test_chunks_close_on_size_and_hold_one_group(tmp_path):
    path = write(tmp_path / "a.mcap", make_frames(120), chunk_size=16 * 1024)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    groups = []
    for i, chunk in enumerate(summary.chunk_indexes):
        topics = {summary.channels[c].topic for c in chunk.message_index_offsets}
        groups.append({tp.TOPICS[t].group for t in topics})
        if i > 0:  # the first chunk also carries the schema records
            assert chunk.uncompressed_size < 16 * 1024 + 8 * 1024
    assert all(len(g) == 1 for g in groups) and len(groups) > 10


def test_flush_interval_puts_data_on_disk(tmp_path, monkeypatch):
    """After flush_interval_s of wall time, a write closes the open chunks (kill-safe)."""
    clock = iter(np.arange(0.0, 100.0, 0.3))
    monkeypatch.setattr("dexforce_core.recording.chunks.time.monotonic", lambda: next(clock))
    writer = _writer(tmp_path, flush_interval_s=1.0)
    partial = tmp_path / "a.mcap.partial"
    sizes = []
    for frame in make_frames(8):
        writer.write(frame)
        sizes.append(partial.stat().st_size)
    writer.abort()
    grown = [i for i in range(1, 8) if sizes[i] > sizes[i - 1]]
    assert grown == [3, 7]  # the clock passes 1.0 s at write 4 and again at write 8


def test_metadata_strings(tmp_path):
    path = write(tmp_path / "a.mcap", make_frames(2))
    with open(path, "rb") as f:
        records = [m for m in make_reader(f).iter_metadata() if m.name == "dexforce"]
    assert len(records) == 1
    assert json.loads(records[0].metadata["fingers"]) == ["ff", "mf", "rf", "th"]


def test_a_finished_file_has_one_dexforce_record_the_labelled_one(tmp_path):
    """A plain MCAP reader that takes the first `dexforce` record gets the final label;
    the start-of-recording copy (for salvage) has its own name."""
    path = tmp_path / "a.mcap"
    with RecordingWriter(path, make_meta(), joint_names=JOINTS) as writer:
        for frame in make_frames(3):
            writer.write(frame)
        writer.finish(success="partial", reason="lid fell shut")
    with open(path, "rb") as f:
        by_name: dict[str, list[dict]] = {}
        for m in make_reader(f).iter_metadata():
            by_name.setdefault(m.name, []).append(m.metadata)
    assert sorted(by_name) == ["dexforce", "dexforce.partial"]
    [final] = by_name["dexforce"]
    assert final["success"] == "partial" and final["outcome_reason"] == "lid fell shut"
    assert "success" not in by_name["dexforce.partial"][0]
    with RecordingReader(path) as rec:
        assert rec.meta.success == "partial" and rec.meta.outcome_reason == "lid fell shut"
