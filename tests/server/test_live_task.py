"""`TaskLiveAdapter`: the live session's binding of a task and the kinesthetic operator."""

from __future__ import annotations

import numpy as np
import pytest

from dexforce_core.errors import ConfigError, NotFoundError
from dexforce_core.hand import in_contact
from dexforce_core.recording import RecordingReader
from server.live import LiveSession
from server.live_task import TaskLiveAdapter


@pytest.fixture(scope="module")
def adapter() -> TaskLiveAdapter:
    return TaskLiveAdapter()


def test_commands_before_a_reset_say_what_to_do():
    fresh = TaskLiveAdapter()
    assert fresh.fingers == ()
    with pytest.raises(ConfigError, match="reset"):
        fresh.step()
    with pytest.raises(NotFoundError, match="slide_cube"):
        fresh.reset("no_such_task", 0)


def test_goals_pull_the_fingertip_and_the_grip_points_are_recorded(adapter):
    adapter.reset("slide_cube", 0)
    tip0 = adapter.frame().x_o[0].copy()
    np.testing.assert_allclose(adapter.operator_goals, tip0[None])  # a reset holds the tips
    goal = tip0[None] + [0.0, 0.0, 0.02]
    adapter.set_operator_goals(goal)
    for _ in range(30):  # 0.5 s
        adapter.step()
    frame = adapter.frame()
    assert frame.x_o[0, 2] > tip0[2] + 0.015
    assert adapter.data.time == pytest.approx(30 * adapter.control_dt)
    np.testing.assert_array_equal(adapter.operator_goals, goal)
    grip_offset = frame.operator - goal  # /operator holds the grip, p_att - x_tip from the goal
    assert 0.003 < np.linalg.norm(grip_offset) < 0.03


def test_scripted_operator_succeeds_like_the_offline_demo(adapter):
    adapter.reset("slide_cube", 0)
    adapter.start_script()
    assert adapter.script_running
    steps = int(round(5.5 / adapter.control_dt))
    for _ in range(steps):
        adapter.step()
    assert not adapter.script_running  # ended on its own
    assert adapter.outcome().label == "success"
    adapter.start_script()
    adapter.set_operator_goals(adapter.operator_goals)  # goals set by hand end the script
    assert not adapter.script_running


def test_a_scripted_live_recording_is_labelled_success_by_the_task(adapter, tmp_path):
    session = LiveSession(lambda: adapter, tmp_path)
    session.start()
    try:
        session.reset("slide_cube", 0)
        session.start_recording()
        session.run_script()
        session.pause()
        goals = [session.step(30).operator_goals["ff"] for _ in range(11)]  # 5.5 s
        done = session.stop_recording()
    finally:
        session.stop()
    assert np.linalg.norm(goals[-1] - goals[0]) > 0.03  # the script moved the goals
    assert done.label == "success" and done.reason.startswith("cube in the goal")
    with RecordingReader(done.path) as rec:
        assert (rec.meta.success, rec.meta.outcome_reason) == (done.label, done.reason)


def test_a_live_recording_is_a_replayable_kinesthetic_demo(adapter, tmp_path):
    session = LiveSession(lambda: adapter, tmp_path, rate_hz=30.0)
    session.start()
    try:
        session.reset("slide_cube", 1)
        session.start_recording()
        session.step(60)  # 1 s of sim, as fast as possible
        path = session.stop_recording().path
    finally:
        session.stop()
    with RecordingReader(path) as rec:
        assert rec.meta.stage == "kinesthetic" and rec.meta.seed == 1
        assert rec.meta.extra["init"] == adapter._env.init
        t = rec.times
        np.testing.assert_allclose(np.diff(t), 1 / 30, atol=1e-6)
        assert {"operator", "objects/cube/pos", "links/ff_tip/pos"} <= set(rec.arrays())
        assert set(rec.scene_assets()) == set(adapter._env.scene_assets)  # compiles alone


def test_record_demo_records_the_script_from_reset_until_it_settles(adapter, tmp_path):
    session = LiveSession(lambda: adapter, tmp_path)
    session.start()
    try:
        snap = session.record_demo("slide_cube", 0)
        assert snap.playing and snap.script_running and snap.recording_id is not None
        assert snap.warning is None  # a reset hand touches nothing
        session.pause()  # step instead of waiting in real time: the same path
        while session.snapshot().recording_id is not None:
            session.step(60)
        done = session.snapshot().last_recording
        assert done is not None and not session.snapshot().playing
    finally:
        session.stop()
    assert done.label == "success" and done.reason.startswith("cube in the goal")
    with RecordingReader(done.path) as rec:
        arrays = rec.arrays()
        assert rec.meta.seed == 0 and rec.meta.extra["operator"] == "live"
    duration = arrays["t"][-1] - arrays["t"][0]
    assert duration == pytest.approx(adapter.demo_s(), abs=0.05)  # as Stage 1 collects it
    assert not in_contact(arrays["f"][0]).any()  # it starts before the press


def test_a_recording_that_starts_in_contact_is_flagged(adapter, tmp_path):
    session = LiveSession(lambda: adapter, tmp_path)
    session.start()
    try:
        session.reset("slide_cube", 0)
        session.run_script()
        session.pause()
        while not in_contact(session.snapshot().frame.f).any():
            session.step(10)
        snap = session.start_recording()
        assert snap.warning is not None and "starts in contact" in snap.warning
        assert "ff" in snap.warning
        done = session.stop_recording()
    finally:
        session.stop()
    with RecordingReader(done.path) as rec:
        assert rec.meta.extra["starts_in_contact"] == ["ff"]
