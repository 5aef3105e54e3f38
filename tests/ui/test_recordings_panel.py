"""The Recordings tab: the recording already shown in the picker can be loaded."""

from __future__ import annotations

from ui_testlib import DEMO, TASK, eventually


def test_the_only_recording_loads_from_the_picker(studio, probe):
    panel = studio.recordings
    assert panel.pick.options == tuple(panel.pick.options)
    assert DEMO in str(panel.pick.value)  # already picked: choosing it again sends nothing
    probe.click(panel.load_button)
    pb = eventually(lambda: studio.playback, what="the recording to load")
    assert pb.primary.id == DEMO and pb.primary.task == TASK
    assert studio.mode == "recording"


def test_showing_returns_what_the_filter_lists(studio, probe):
    panel = studio.recordings
    assert [i.id for i in panel.shown()] == [DEMO]
    probe.set_gui(panel.stage, "replay")
    eventually(lambda: panel.shown() == [], what="the stage filter")
    assert "0 recording" in panel.summary.content
