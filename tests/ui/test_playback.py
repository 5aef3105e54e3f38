"""Handle-level tests of a loaded recording: timeline, overlays, k_f, playback, annotate."""

from __future__ import annotations

import numpy as np
import pytest
from ui_testlib import DEMO, TASK, drawn, eventually

from dexforce_core.control import K_F_DEFAULT
from studio_ui.scene import FORCE_M_PER_N, MIN_ARROW_N


def test_loading_a_recording_sets_timeline_and_overlays(studio):
    pb = studio.load_recording(TASK, DEMO)
    a = pb.primary.arrays
    eventually(lambda: drawn(studio, DEMO), what="the recording drawn")
    slider = studio.timeline.slider
    assert not slider.disabled
    assert slider.min == pytest.approx(a["t"][0]) and slider.max == pytest.approx(a["t"][-1])
    assert slider.step == pytest.approx(1 / 30)
    assert slider.precision == 2  # the page shows t to 2 decimals
    assert DEMO in studio.timeline.readout.content
    np.testing.assert_allclose(studio.scene.tips["ff"].position, a["x_o"][0, 0], atol=1e-6)
    np.testing.assert_allclose(
        studio.scene.targets["ff"].position, a["x_o"][0, 0] + K_F_DEFAULT * a["f"][0, 0], atol=1e-6
    )
    assert studio.scene.mj_scene is not None  # the hand is drawn
    assert not studio.scene.stage2["ff"].visible  # nothing to compare with
    assert studio.annotate.label.value == "success"
    assert any(DEMO in o for o in studio.recordings.pick.options)


def test_scrubbing_moves_the_scene_to_that_frame(studio, probe):
    pb = studio.load_recording(TASK, DEMO)
    eventually(lambda: drawn(studio, DEMO), what="the recording drawn")
    a = pb.primary.arrays
    i = int(np.argmax(np.linalg.norm(a["f"][:, 0], axis=-1)))  # a frame pressing on the cube
    t = float(a["t"][i])
    sent = probe.set_gui(studio.timeline.slider, t)
    probe.wait_for(  # the page is sent the blue sphere at that frame's fingertip
        lambda m: (
            m.type == "SetPositionMessage"
            and m.fields["name"] == "/overlays/tips/ff"
            and np.allclose(m.fields["position"], a["x_o"][i, 0], atol=1e-5)
        ),
        after=sent,
    )
    assert pb.t == pytest.approx(t)
    points = studio.scene.forces.points
    assert np.linalg.norm(a["f"][i, 0]) > MIN_ARROW_N
    np.testing.assert_allclose(points[0, 1] - points[0, 0], a["f"][i, 0] * FORCE_M_PER_N, atol=1e-6)


def test_k_f_moves_targets_and_the_plot(studio, probe):
    pb = studio.load_recording(TASK, DEMO)
    a = pb.primary.arrays
    i = int(np.argmax(np.linalg.norm(a["f"][:, 0], axis=-1)))
    studio.request_seek(float(a["t"][i]))
    eventually(lambda: pb.t == pytest.approx(float(a["t"][i])), what="seek")
    probe.set_gui(studio.tuning.k_f_slider, 0.01)
    expected = a["x_o"][i, 0] + 0.01 * a["f"][i, 0]
    eventually(
        lambda: (
            "ff" in studio.scene.targets  # overlays are built on the frame thread
            and np.allclose(studio.scene.targets["ff"].position, expected, atol=1e-6)
        ),
        what="targets at k_f = 0.01",
    )
    assert studio.tuning.k_f_field.input.value == "0.01"  # the exact field follows
    kf_col = next(k for k, s in enumerate(studio.timeline.chart.series) if "k_f|f|" in s["label"])
    data = studio.timeline.chart.data
    fmag = np.linalg.norm(a["f"][:, 0], axis=-1)
    assert data[kf_col].max() == pytest.approx(10.0 * fmag.max(), rel=0.05)  # mm, max-binned


def test_play_speed_loop_and_frame_steps(studio):
    pb = studio.load_recording(TASK, DEMO)
    studio.set_speed(4.0)
    studio.set_loop(True)
    studio.toggle_play()
    eventually(lambda: pb.t > 1.0, timeout=3, what="4x playback")
    eventually(lambda: pb.t < 0.5, timeout=4, what="loop back to the start")
    studio.toggle_play()
    studio.step_frames(3)
    assert not pb.playing
    t3 = pb.t
    studio.step_frames(-1)
    assert pb.t == pytest.approx(t3 - 1 / 30, abs=1e-6)
    eventually(lambda: studio.timeline.slider.value == pytest.approx(pb.t), what="slider")


def test_annotation_is_saved_into_the_recording(studio, probe):
    studio.load_recording(TASK, DEMO)
    panel = studio.annotate
    probe.set_gui(studio.timeline.slider, 1.0)
    eventually(lambda: studio.playback.t == pytest.approx(1.0), what="seek")
    probe.set_gui(panel.trim_buttons, "start here")
    eventually(lambda: panel.trim_start.input.value == "1.00", what="trim start")
    panel.trim_end.set(4.0)
    panel.label.value = "partial"
    panel.notes.value = "slipped at the end"
    panel.save()
    info = studio.services.store.info(TASK, DEMO)
    assert info.label == "partial"
    reader = studio.services.store.reader(TASK, DEMO)
    assert reader.trim == pytest.approx((1.0, 4.0))
    assert reader.meta.extra["notes"] == "slipped at the end"
    assert studio.playback.t == pytest.approx(1.0)  # reloaded where it was
    assert any(e.kind == "trim" for e in studio.playback.primary.events)


def test_timeline_keys_are_not_keys_that_fields_and_sliders_use(studio):
    """The page's hotkeys fire wherever the focus is (viser ignores them only in text
    inputs): an arrow key on the focused k_f slider also stepped the timeline."""
    widget_keys = {"arrowleft", "arrowright", "arrowup", "arrowdown", "home", "end", "pageup",
                   "pagedown", "space", "enter", "tab", "backspace", "delete"}  # fmt: skip
    hotkeys = {c._impl.props.hotkey for c in studio.timeline.commands.values()}  # noqa: SLF001
    assert hotkeys and not hotkeys & widget_keys
    assert all(len(k) == 1 and k.isalpha() for k in hotkeys)


def test_the_chart_cursor_and_readout_catch_up_with_a_quick_scrub(studio, probe):
    pb = studio.load_recording(TASK, DEMO)
    eventually(lambda: drawn(studio, DEMO), what="the recording drawn")
    for t in (1.0, 2.0, 3.0):  # faster than the chart's 10 Hz: the last one must show
        probe.set_gui(studio.timeline.slider, t)
    eventually(lambda: pb.t == pytest.approx(3.0), what="seek")

    def cursor_t() -> float:
        x, *cols = (np.asarray(c) for c in studio.timeline.chart.data)
        return float(x[np.argmax(cols[studio.chart._cursor_col])])  # noqa: SLF001

    eventually(lambda: cursor_t() == pytest.approx(3.0), what="the cursor at 3 s")
    eventually(lambda: "t =   3.00" in studio.timeline.readout.content, what="the readout")
