"""Annotating rewrites a recording safely: labels persist; interruptions change nothing."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from rec_helpers import demo_recording

from dexforce_core.errors import ConfigError, RecordingError
from dexforce_core.recording import Annotation, RecordingReader, annotate, salvage_dir
from dexforce_core.recording import topics as tp
from dexforce_core.recording.chunks import ChunkedMcapWriter


def _content(path):
    with RecordingReader(path) as rec:
        return rec.arrays(), [m for m in rec.messages() if m[0] != tp.EVENTS]


def test_labels_persist_in_meta_and_events(tmp_path):
    recording = demo_recording(tmp_path)
    arrays, messages = _content(recording)
    annotate(
        recording,
        success="failure",
        notes="slipped",
        trim=(0.2, 1.5),
        events=[Annotation(0.3, 0.5, "slip")],
    )
    annotate(recording, success="success", events=[Annotation(1.0, 1.0, "lift", "clean")])
    with RecordingReader(recording, validate=True) as rec:
        assert rec.meta.success == "success"
        assert rec.meta.extra == {"notes": "slipped", "trim": [0.2, 1.5]}
        assert rec.trim == (0.2, 1.5)
        events = [(e.kind, e.label, e.t0, e.t1, e.notes) for e in rec.events()]
        assert events == [
            ("outcome", "success", 0.0, rec.times[-1], "slipped"),  # replaced, not duplicated
            ("trim", "trim", 0.2, 1.5, ""),
            ("annotation", "slip", 0.3, 0.5, ""),
            ("annotation", "lift", 1.0, 1.0, "clean"),
        ]
    new_arrays, new_messages = _content(recording)
    assert sorted(new_messages) == sorted(messages)  # every message kept byte for byte
    for key in arrays:
        np.testing.assert_array_equal(new_arrays[key], arrays[key])


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"success": "great"}, "allowed: success, partial, failure"),
        ({"trim": (1.0, 0.5)}, "trim t1"),
        ({"trim": (0.1,)}, r"\(t0, t1\)"),
        ({"events": ["lift"]}, "Annotation"),
    ],
)
def test_bad_labels_change_nothing(tmp_path, kw, match):
    recording = demo_recording(tmp_path)
    before = recording.read_bytes()
    with pytest.raises(ConfigError, match=match):
        annotate(recording, **kw)
    assert recording.read_bytes() == before


def test_failing_rename_leaves_the_original(tmp_path, monkeypatch):
    recording = demo_recording(tmp_path)
    before = recording.read_bytes()

    def boom(src, dst):
        raise OSError("disk gone")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(RecordingError, match="unchanged"):
        annotate(recording, success="success")
    monkeypatch.undo()
    assert recording.read_bytes() == before
    assert sorted(p.name for p in recording.parent.iterdir()) == ["demo.mcap"]  # no temp left
    with RecordingReader(recording, validate=True) as rec:
        assert rec.meta.success is None


def test_failure_mid_write_leaves_the_original(tmp_path, monkeypatch):
    recording = demo_recording(tmp_path)
    before = recording.read_bytes()
    calls = []
    original_add = ChunkedMcapWriter.add

    def add(self, *args):
        calls.append(1)
        if len(calls) == 100:
            raise OSError("no space left on device")
        original_add(self, *args)

    monkeypatch.setattr(ChunkedMcapWriter, "add", add)
    with pytest.raises(RecordingError):
        annotate(recording, notes="x")
    assert recording.read_bytes() == before
    assert sorted(p.name for p in recording.parent.iterdir()) == ["demo.mcap"]


def test_process_killed_before_rename_leaves_the_original(tmp_path):
    recording = demo_recording(tmp_path)
    """A real crash: the annotating process dies (SIGKILL) just before the rename."""
    before = recording.read_bytes()
    script = textwrap.dedent(
        f"""
        import os, signal
        from dexforce_core.recording import annotate
        os.replace = lambda *a: os.kill(os.getpid(), signal.SIGKILL)
        annotate({str(recording)!r}, success="success")
        """
    )
    result = subprocess.run([sys.executable, "-c", script], timeout=60)
    assert result.returncode == -signal.SIGKILL
    assert recording.read_bytes() == before
    assert len(list(recording.parent.glob(".demo.mcap.*.tmp"))) == 1  # the complete temp file
    salvage_dir(recording.parent)  # start-up clean-up removes it
    assert sorted(p.name for p in recording.parent.iterdir()) == ["demo.mcap"]
    with RecordingReader(recording, validate=True) as rec:
        assert rec.meta.success is None
