"""`dexforce targets`: x_f = x_o + k_f f per finger, in the palm frame, as a ROS 2 MCAP
(read back here with mcap-ros2-support) or a CSV."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from ros2_bagmaker import Truth

from dexforce_core.errors import ConfigError
from dexforce_core.interop.ros2_targets import write_targets
from dexforce_core.recording import RecordingReader, annotate

K_F = 0.0061


def _expected(recording: Path, truth: Truth, k_f: float) -> tuple[np.ndarray, np.ndarray]:
    """x_f of the recording in the palm frame, with the palm pose of the simulation."""
    with RecordingReader(recording) as r:
        a = r.arrays()
    x_f = a["x_o"] + k_f * a["f"]
    return a["t"], (x_f - truth.p_palm) @ truth.R_palm  # R^T (x - p), row-wise


def read_mcap(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.name == "geometry_msgs/msg/PointStamped"
            assert (schema.encoding, channel.message_encoding) == ("ros2msg", "cdr")
            p = decoded.point
            stamp = decoded.header.stamp
            out.setdefault(channel.topic, []).append(
                (message.log_time, decoded.header.frame_id, stamp.sec, stamp.nanosec, p.x, p.y, p.z)
            )
    return out


def test_mcap_targets_read_back_equal_x_f_in_the_palm_frame(studio_recording, truth, tmp_path):
    out = tmp_path / "targets.mcap"
    info = write_targets(studio_recording, out, K_F)
    t, x_b = _expected(studio_recording, truth, K_F)
    topics = read_mcap(out)
    assert sorted(topics) == ["/dexforce/targets/ff", "/dexforce/targets/th"]
    with RecordingReader(studio_recording) as r:
        fingers, start_ns = r.meta.fingers, r.meta.extra["ros2"]["start_ns"]
    for i, f in enumerate(fingers):
        rows = topics[f"/dexforce/targets/{f}"]
        assert len(rows) == len(t) == info["frames"]
        log, frame, sec, nsec = (np.array([r[k] for r in rows]) for k in range(4))
        assert set(frame) == {"ah_palm_link"} and set(sec) == {0} and set(nsec) == {0}
        np.testing.assert_array_equal(log, start_ns + np.round(t * 1e9).astype(np.int64))
        np.testing.assert_allclose(np.array([r[4:] for r in rows]), x_b[:, i], atol=1e-12)
    assert np.ptp(x_b, axis=0).max() > 0.01  # the fingers move: the values mean something


def test_csv_targets(studio_recording, truth, tmp_path):
    out = tmp_path / "targets.csv"
    write_targets(studio_recording, out, K_F)
    t, x_b = _expected(studio_recording, truth, K_F)
    with open(out) as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t_s", "ff_x_m", "ff_y_m", "ff_z_m", "th_x_m", "th_y_m", "th_z_m"]
    values = np.array(rows[1:], dtype=float)
    np.testing.assert_array_equal(values[:, 0], t)
    np.testing.assert_array_equal(values[:, 1:], x_b.reshape(len(t), -1))


def test_the_trim_is_honoured_and_k_f_matters(studio_recording, tmp_path):
    rec = tmp_path / "trimmed.mcap"
    rec.write_bytes(studio_recording.read_bytes())
    annotate(rec, trim=(0.5, 1.0))
    info = write_targets(rec, tmp_path / "a.csv", 0.0)
    assert info["frames"] == 16  # 0.5 .. 1.0 s at 30 Hz
    full = write_targets(rec, tmp_path / "b.csv", 0.0, trim=False)
    assert full["frames"] > 40
    a = np.loadtxt(tmp_path / "b.csv", delimiter=",", skiprows=1)
    write_targets(rec, tmp_path / "c.csv", 0.02, trim=False)
    c = np.loadtxt(tmp_path / "c.csv", delimiter=",", skiprows=1)
    assert np.abs(c[:, 1:] - a[:, 1:]).max() > 1e-3  # the demo presses


def test_bad_requests_write_nothing(studio_recording, tmp_path):
    for out, k_f, match in [
        (tmp_path / "x.txt", K_F, "allowed suffixes .mcap, .csv"),
        (tmp_path / "x.mcap", float("nan"), "k_f"),
        (tmp_path / "x.csv", 0.2, "out of range"),
    ]:
        with pytest.raises(ConfigError, match=match):
            write_targets(studio_recording, out, k_f)
    with pytest.raises(ConfigError, match="topic prefix"):
        write_targets(studio_recording, tmp_path / "y.mcap", K_F, topic_prefix="targets/")
    existing = tmp_path / "z.csv"
    existing.write_text("keep me")
    with pytest.raises(ConfigError, match="exists"):
        write_targets(studio_recording, existing, K_F)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["z.csv"]
    assert existing.read_text() == "keep me"
