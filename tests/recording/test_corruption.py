"""Untrusted input: every failure is a RecordingError with a message, never another type."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
from mcap.writer import Writer
from rec_helpers import JOINTS, demo_recording, make_frames, make_meta

from dexforce_core.errors import RecordingError
from dexforce_core.recording import RecordingReader, salvage
from dexforce_core.recording import topics as tp
from dexforce_core.recording.meta import METADATA_NAME, metadata_record
from dexforce_core.recording.rewrite import write_recording


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A 0.5 s recording with several chunks, images and events (every record kind)."""
    path = tmp_path_factory.mktemp("small") / "small.mcap"
    frames = make_frames(15, image_every=4)
    from dexforce_core.recording import RecordingWriter

    with RecordingWriter(
        path, make_meta(), joint_names=JOINTS, scene_xml="<m/>", chunk_size=4096
    ) as w:
        for frame in frames:
            w.write(frame)
        w.add_event(0.1, 0.2, "touch")
    return path.read_bytes()


def _read_everything(path, validate: bool) -> None:
    with RecordingReader(path, validate=validate) as rec:
        rec.arrays()
        rec.frame_at(0.2)
        rec.events()
        rec.image_at(0.1)


def test_truncation_at_many_offsets(tmp_path, small):
    offsets = sorted(
        {
            *np.linspace(0, len(small) - 1, 80).astype(int),
            0,
            1,
            8,
            9,
            len(small) - 8,
            len(small) - 1,
        }
    )
    recovered = []
    for cut in offsets:
        path = tmp_path / f"cut{cut}.mcap"
        path.write_bytes(small[:cut])
        for validate in (True, False):
            with pytest.raises(RecordingError):
                _read_everything(path, validate)
        partial = tmp_path / f"salvage{cut}.mcap.partial"
        partial.write_bytes(small[:cut])
        try:  # salvage recovers something or says why not; nothing else
            with RecordingReader(salvage(partial), validate=True) as rec:
                recovered.append(len(rec.arrays()["t"]))
        except RecordingError as exc:
            assert "exists" not in str(exc)
    assert len(recovered) > len(offsets) // 2 and max(recovered) == 15


def test_random_byte_flips_are_all_detected_with_validate(tmp_path, small):
    rng = np.random.default_rng(0)
    positions = [*rng.integers(0, len(small), size=150), 0, len(small) - 1]
    for k, pos in enumerate(positions):
        data = bytearray(small)
        data[pos] ^= int(rng.integers(1, 256))
        path = tmp_path / f"flip{k}.mcap"
        path.write_bytes(bytes(data))
        with pytest.raises(RecordingError):
            _read_everything(path, validate=True)
        # Without validation a flip may go unnoticed, but never escapes as another type.
        with contextlib.suppress(RecordingError):
            _read_everything(path, validate=False)


def test_the_original_reads_with_validate(tmp_path, small):
    path = tmp_path / "ok.mcap"
    path.write_bytes(small)
    _read_everything(path, validate=True)


@pytest.mark.parametrize("content", [b"", b"hello world", b"\x89MCAP0\r\n" * 3])
def test_not_mcap(tmp_path, content):
    path = tmp_path / "x.mcap"
    path.write_bytes(content)
    for validate in (True, False):
        with pytest.raises(RecordingError, match=str(path)):
            RecordingReader(path, validate=validate)


def test_missing_file(tmp_path):
    with pytest.raises(RecordingError, match="No such file"):
        RecordingReader(tmp_path / "nope.mcap")


def _handmade(path, topics: dict[str, str]) -> None:
    """An MCAP file with one message per topic under the given schema names."""
    with open(path, "wb") as f:
        w = Writer(f, enable_data_crcs=True)
        w.start()
        w.add_metadata(METADATA_NAME, metadata_record(make_meta(), JOINTS))
        for topic, schema_name in topics.items():
            sid = w.register_schema(schema_name, "jsonschema", b"{}")
            cid = w.register_channel(topic, "json", sid)
            w.add_message(cid, 0, b"{}", 0)
        w.finish()


@pytest.mark.parametrize(
    ("topics", "match"),
    [
        ({tp.FINGERTIPS: "dexforce.Fingertips"}, "missing topics /hand/joints"),
        (
            {tp.FINGERTIPS: "foo.Bar", tp.JOINTS: "foxglove.JointStates"},
            "expected 'dexforce.Fingertips'",
        ),
        (
            {tp.FINGERTIPS: "dexforce.Fingertips", tp.JOINTS: "foxglove.JointStates", "/x": "y"},
            "unknown topic '/x'",
        ),
        (
            {tp.FINGERTIPS: "dexforce.Fingertips", tp.JOINTS: "foxglove.JointStates"},
            "does not match dexforce.Fingertips",
        ),
    ],
)
def test_contract_violations(tmp_path, topics, match):
    path = tmp_path / "bad.mcap"
    _handmade(path, topics)
    with pytest.raises(RecordingError, match=match):
        _read_everything(path, validate=True)


def test_arrays_attachment_that_disagrees_with_topics_is_rejected_by_validate(tmp_path):
    recording = demo_recording(tmp_path)
    with RecordingReader(recording) as rec:
        arrays = {k: v.copy() for k, v in rec.arrays().items()}
        messages = list(rec.messages())
        arrays["f"][3, 1, 2] += 1.0
        tampered = tmp_path / "tampered.mcap"
        write_recording(tampered, rec.meta, rec.joint_names, None, messages, arrays)
    with pytest.raises(RecordingError, match="disagrees with the topics on 'f'"):
        RecordingReader(tampered, validate=True)
