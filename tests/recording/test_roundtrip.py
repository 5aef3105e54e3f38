"""Every field written comes back: arrays, frames, images, events, metadata, scene."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.reader import make_reader
from rec_helpers import JOINTS, SCENE_XML, demo_recording, make_frames, make_meta, write

from dexforce_core.errors import ConfigError, RecordingError
from dexforce_core.recording import Frame, RecordingReader, RecordingWriter


def _assert_frame_equal(got: Frame, want: Frame) -> None:
    assert got.t == want.t
    for key in ("x_o", "f", "moment", "contact", "q", "qd", "tau", "targets", "operator"):
        a, b = getattr(got, key), getattr(want, key)
        assert (a is None) == (b is None), key
        if a is not None:
            np.testing.assert_array_equal(a, b, err_msg=key)
    for kind in ("objects", "links"):
        assert list(getattr(got, kind)) == list(getattr(want, kind))
        for name, (pos, quat) in getattr(want, kind).items():
            np.testing.assert_array_equal(getattr(got, kind)[name][0], pos)
            np.testing.assert_array_equal(getattr(got, kind)[name][1], quat)


def test_every_array_round_trips_exactly(tmp_path):
    recording = demo_recording(tmp_path)
    frames = make_frames(60, image_every=3)
    with RecordingReader(recording) as rec:
        a = rec.arrays()
        assert rec.meta == make_meta()
        assert rec.joint_names == JOINTS
        assert rec.scene_xml == SCENE_XML
        np.testing.assert_array_equal(a["t"], [f.t for f in frames])
        np.testing.assert_array_equal(rec.times, a["t"])
        assert rec.duration == pytest.approx(59 / 30)
        for key in ("x_o", "f", "moment", "contact", "q", "qd", "tau", "targets"):
            np.testing.assert_array_equal(a[key], np.stack([getattr(f, key) for f in frames]))
        assert a["contact"].dtype == bool and a["x_o"].shape == (60, 4, 3)
        for kind, names in (("objects", ["cube"]), ("links", ["palm", "ff_distal", "th_distal"])):
            for name in names:
                pos = np.stack([getattr(f, kind)[name][0] for f in frames])
                quat = np.stack([getattr(f, kind)[name][1] for f in frames])
                np.testing.assert_array_equal(a[f"{kind}/{name}/pos"], pos)
                np.testing.assert_array_equal(a[f"{kind}/{name}/quat"], quat)
        assert "operator" not in a
        with pytest.raises(ValueError):
            a["x_o"][0, 0, 0] = 1.0  # the cached arrays are read-only


def test_topics_decode_to_the_same_arrays(tmp_path):
    recording = demo_recording(tmp_path)
    """The arrays attachment and the JSON topics (what validate=True decodes) agree."""
    with RecordingReader(recording) as fast, RecordingReader(recording, validate=True) as slow:
        a, b = fast.arrays(), slow.arrays()
        assert set(a) == set(b)
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_frame_at_is_the_frame_at_or_before(tmp_path):
    recording = demo_recording(tmp_path)
    frames = make_frames(60, image_every=3)
    with RecordingReader(recording) as rec:
        _assert_frame_equal(rec.frame_at(frames[10].t), frames[10])
        _assert_frame_equal(rec.frame_at(frames[10].t + 0.02), frames[10])
        _assert_frame_equal(rec.frame_at(-5.0), frames[0])
        _assert_frame_equal(rec.frame_at(100.0), frames[-1])
        assert rec.frame_at(1.0).image is None
        with pytest.raises(ConfigError):
            rec.frame_at(float("nan"))


def test_kinesthetic_two_fingers_operator_png_images(tmp_path):
    meta = make_meta(("ff", "th"), stage="kinesthetic", extra={"target": "observed", "n": [1, 2]})
    frames = make_frames(20, ("ff", "th"), targets=False, operator=True, objects=(), image_every=2)
    path = write(tmp_path / "k.mcap", frames, meta, image_format="png")
    with RecordingReader(path) as rec:
        assert rec.meta.extra == {"target": "observed", "n": [1, 2]}
        a = rec.arrays()
        assert "targets" not in a and not any(k.startswith("objects/") for k in a)
        np.testing.assert_array_equal(a["operator"], np.stack([f.operator for f in frames]))
        _assert_frame_equal(rec.frame_at(frames[5].t), frames[5])
        assert rec.has_images
        np.testing.assert_array_equal(rec.image_at(frames[4].t), frames[4].image)  # PNG: exact
        np.testing.assert_array_equal(rec.image_at(frames[4].t + 0.02), frames[4].image)  # nearest
        np.testing.assert_array_equal(rec.image_at(frames[6].t - 0.02), frames[6].image)


def test_jpeg_images_are_close(tmp_path):
    recording = demo_recording(tmp_path)
    frames = make_frames(60, image_every=3)
    with RecordingReader(recording) as rec:
        image = rec.image_at(frames[9].t)
        assert image.shape == (24, 32, 3) and image.dtype == np.uint8
        assert np.abs(image.astype(int) - frames[9].image).mean() < 4  # JPEG quality 90


def test_no_images(tmp_path):
    path = write(tmp_path / "a.mcap", make_frames(5))
    with RecordingReader(path) as rec:
        assert not rec.has_images and rec.image_at(0.0) is None and rec.events() == []


def test_finish_labels_outcome_and_events(tmp_path):
    path = tmp_path / "a.mcap"
    with RecordingWriter(path, make_meta(), joint_names=JOINTS) as writer:
        for frame in make_frames(10):
            writer.write(frame)
        writer.add_event(0.1, 0.2, "grasp", notes="firm")
        final = writer.finish(success="partial", reason="box tipped back")
    assert final == path and not path.with_name("a.mcap.partial").exists()
    with RecordingReader(path) as rec:
        assert rec.meta.success == "partial" and rec.meta.outcome_reason == "box tipped back"
        assert rec.scene_xml is None
        [event] = rec.events()
        assert (event.t0, event.t1, event.label, event.notes, event.kind) == (
            0.1,
            0.2,
            "grasp",
            "firm",
            "annotation",
        )


def test_mcap_level_contract(tmp_path):
    recording = demo_recording(tmp_path)
    """Timestamps, encodings, compression and metadata as the issue specifies."""
    with open(recording, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = ["/hand/fingertips", "/hand/joints", "/hand/targets", "/objects", "/tf", "/scene"]
        assert {c.topic for c in summary.channels.values()} == {
            *topics,
            "/scene/models",
            "/camera/wrist",
        }
        assert all(c.message_encoding == "json" for c in summary.channels.values())
        assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
        assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}
        for _, _, message in reader.iter_messages(topics=["/hand/fingertips"]):
            t = json.loads(message.data)["t"]
            assert message.log_time == message.publish_time == round(t * 1e9)
        [record] = [m for m in reader.iter_metadata() if m.name == "dexforce"]
        assert all(isinstance(v, str) for v in record.metadata.values())
        assert json.loads(record.metadata["joint_names"]) == list(JOINTS)
        assert record.metadata["stage"] == "replay" and json.loads(record.metadata["k_f"]) == 0.0045
        assert [a.name for a in reader.iter_attachments()][0] == "scene.xml"


def test_images_at_picks_what_image_at_picks_in_one_pass(tmp_path):
    recording = demo_recording(tmp_path)  # an image every 3rd frame
    with RecordingReader(recording) as rec:
        t = np.concatenate([rec.times, [-1.0, 99.0]])
        images, image_t = rec.images_at(t)
        assert images.shape == (len(t), 24, 32, 3) and images.dtype == np.uint8
        for k in range(len(t)):
            np.testing.assert_array_equal(images[k], rec.image_at(t[k]))
        assert np.abs(image_t[:-2] - rec.times).max() <= 2 / 30 + 1e-9  # frames 58, 59: 57
    no_images = write(tmp_path / "b.mcap", make_frames(3))
    with RecordingReader(no_images) as rec, pytest.raises(RecordingError, match="no wrist images"):
        rec.images_at([0.0])
