"""Playback and the composed scene view: time, loop, frame steps, Stage-1/Stage-2 roles."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from ui_testlib import DEMO, TASK

from dexforce_core.recording import RecordingReader
from studio_ui.tracks import Playback, Track


@pytest.fixture(scope="module")
def demo(demo_dir) -> Track:
    return Track.open(RecordingReader(demo_dir / TASK / f"{DEMO}.mcap"), TASK, DEMO)


def as_replay(track: Track) -> Track:
    """The same frames presented as a Stage-2 replay of `track` (a stand-in companion)."""
    meta = dataclasses.replace(track.meta, stage="replay", source_id=track.id, k_f=0.0045)
    arrays = dict(track.arrays, x_o=track.arrays["x_o"] + [0.0, 0.0, 0.001])
    return dataclasses.replace(track, id="rep", meta=meta, arrays=arrays)


def test_advance_stops_at_the_end_or_loops(demo):
    pb = Playback(demo)
    pb.playing, pb.speed = True, 2.0
    assert pb.advance(1.0) and pb.t == pytest.approx(2.0)
    pb.advance(10.0)
    assert pb.t == pb.t_end and not pb.playing
    pb.playing, pb.loop = True, True
    pb.advance(0.5)
    assert pb.t == pytest.approx(pb.t_start + 1.0, abs=1e-9)  # wrapped 2 x 0.5 s past the end


def test_step_moves_whole_frames_and_pauses(demo):
    pb = Playback(demo)
    pb.playing = True
    assert pb.step(5) == pytest.approx(demo.t[5])
    assert not pb.playing
    assert pb.step(-10) == pytest.approx(demo.t[0])


def test_view_of_a_demo_has_targets_for_k_f(demo):
    pb = Playback(demo)
    i = 60
    view = pb.view_at(float(demo.t[i]), 0.01)
    np.testing.assert_allclose(view.tips, demo.arrays["x_o"][i])
    np.testing.assert_allclose(view.targets, demo.arrays["x_o"][i] + 0.01 * demo.arrays["f"][i])
    assert view.stage2_tips is None
    assert view.data is not None  # posed: the cube where the recording says
    body = view.scene.model.body("cube").id
    np.testing.assert_allclose(view.data.xpos[body], demo.arrays["objects/cube/pos"][i], atol=1e-9)


def test_between_frames_the_view_is_interpolated(demo):
    i = 70
    t = float(demo.t[i] + demo.t[i + 1]) / 2
    view = Playback(demo).view_at(t, 0.0)
    x_o = demo.arrays["x_o"]
    np.testing.assert_allclose(view.tips, (x_o[i] + x_o[i + 1]) / 2)
    body = view.scene.model.body("cube").id
    quat = view.data.xquat[body]
    assert np.linalg.norm(quat) == pytest.approx(1.0)


def test_replay_with_source_shows_stage1_blue_stage2_green(demo):
    rep = as_replay(demo)
    for pb in (Playback(rep, demo), Playback(demo, rep)):
        i = 30
        view = pb.view_at(float(demo.t[i]), 0.0045)
        np.testing.assert_allclose(view.tips, demo.arrays["x_o"][i])
        np.testing.assert_allclose(view.stage2_tips, rep.arrays["x_o"][i])
        assert pb.stage1 is demo
