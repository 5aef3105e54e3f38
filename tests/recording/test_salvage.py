"""Crash safety: a writer killed with SIGKILL loses at most the last second after salvage."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rec_helpers import JOINTS, demo_recording, make_frames, make_meta, write

from dexforce_core.errors import RecordingError
from dexforce_core.recording import RecordingReader, RecordingWriter, salvage, salvage_dir

HERE = Path(__file__).resolve().parent

WRITER_SCRIPT = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {here!r})
    from rec_helpers import JOINTS, SCENE_XML, make_frames, make_meta
    from dexforce_core.recording import RecordingWriter

    writer = RecordingWriter({path!r}, make_meta(), joint_names=JOINTS, scene_xml=SCENE_XML)
    start = time.monotonic()
    for i, frame in enumerate(make_frames(900, image_every=5)):
        time.sleep(max(0.0, start + frame.t - time.monotonic()))  # real time, 30 Hz
        writer.write(frame)
        print(i, flush=True)
    """
)


def test_sigkill_mid_recording_loses_at_most_one_second(tmp_path):
    path = tmp_path / "demo.mcap"
    script = WRITER_SCRIPT.format(here=str(HERE), path=str(path))
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        last = -1
        for line in proc.stdout:
            last = int(line)
            if last >= 75:  # 2.5 s of recording: two interval flushes and a half
                break
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
    assert last >= 75, "the writer subprocess did not start"
    partial = path.with_name("demo.mcap.partial")
    assert partial.exists() and not path.exists()
    assert salvage(partial) == path and not partial.exists()
    written = make_frames(last + 1, image_every=5)
    with RecordingReader(path, validate=True) as rec:
        a = rec.arrays()
        n = len(a["t"])
        assert last + 1 - n <= 31, f"lost {last + 1 - n} frames of {last + 1}"  # 1 s at 30 Hz + 1
        np.testing.assert_array_equal(a["x_o"], np.stack([f.x_o for f in written[:n]]))
        np.testing.assert_array_equal(
            a["links/palm/quat"], np.stack([f.links["palm"][1] for f in written[:n]])
        )
        assert rec.meta.extra["salvaged"] is True and rec.scene_xml is not None
        assert rec.has_images and rec.image_at(a["t"][-1]) is not None


def test_salvage_of_a_cut_file_keeps_frames_every_topic_reached(tmp_path):
    path = write(tmp_path / "a.mcap", make_frames(60, image_every=3), chunk_size=8 * 1024)
    data = path.read_bytes()
    with RecordingReader(path) as rec:
        full = rec.arrays()
    partial = tmp_path / "cut.mcap.partial"
    partial.write_bytes(data[: len(data) // 3])
    with RecordingReader(salvage(partial), validate=True) as rec:
        a = rec.arrays()
        n = len(a["t"])
        assert 0 < n < 60
        for key in a:
            if key != "image_t":
                np.testing.assert_array_equal(a[key], full[key][:n], err_msg=key)


def test_salvage_refusals(tmp_path):
    recording = demo_recording(tmp_path)
    header_only = tmp_path / "empty.mcap.partial"
    header_only.write_bytes(recording.read_bytes()[:40])
    with pytest.raises(RecordingError, match="no 'dexforce' metadata"):
        salvage(header_only)
    assert header_only.exists()  # nothing recoverable: left as it was
    clash = recording.with_name("demo.mcap.partial")
    clash.write_bytes(recording.read_bytes())
    with pytest.raises(RecordingError, match="exists"):
        salvage(clash)


def test_salvage_dir_at_start_up(tmp_path):
    task = tmp_path / "flip_box"
    task.mkdir()
    good = write(task / "a.mcap", make_frames(10))
    good.rename(task / "b.mcap.partial")  # a finished file under a partial name salvages too
    (task / "c.mcap.partial").write_bytes(b"garbage")
    (task / ".d.mcap.123.tmp").write_bytes(b"left by an interrupted annotate")
    assert salvage_dir(tmp_path) == [task / "b.mcap"]
    assert sorted(p.name for p in task.iterdir()) == ["b.mcap", "c.mcap.partial"]


def test_salvage_prefers_the_final_metadata_and_writes_one_record(tmp_path):
    """A file killed after `finish` wrote its labelled record (but before the rename)
    keeps that label; the salvaged file, like any finished one, has one `dexforce` record."""
    with RecordingWriter(tmp_path / "a.mcap", make_meta(), joint_names=JOINTS) as writer:
        for frame in make_frames(10):
            writer.write(frame)
        labelled = writer.finish(success="success")
    partial = labelled.rename(tmp_path / "b.mcap.partial")
    with RecordingReader(salvage(partial)) as rec:
        assert rec.meta.success == "success" and rec.meta.extra["salvaged"] is True
    with open(tmp_path / "b.mcap", "rb") as f:
        names = [m.name for m in make_reader(f).iter_metadata()]
    assert names == ["dexforce"]
