"""LiveSession mechanics (one thread, command queue, snapshots, recording) on a real MuJoCo box."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest
from box_adapter import BoxAdapter

from dexforce_core.errors import ConfigError
from dexforce_core.recording import RecordingReader
from server.live import LiveSession
from server.live_types import LiveUnavailableError


@pytest.fixture
def session(data_dir: Path):
    s = LiveSession(BoxAdapter, data_dir)
    s.start()
    yield s
    s.stop()


def test_reset_step_and_snapshots(session: LiveSession) -> None:
    snap = session.reset("box", seed=4)
    assert snap.task == "box" and snap.seed == 4 and not snap.playing and snap.sim_time == 0
    again = session.reset("box", seed=4)
    np.testing.assert_array_equal(snap.qpos, again.qpos)  # seeded, deterministic
    stepped = session.step(6)
    assert stepped.sim_time == pytest.approx(6 * 0.02)
    assert stepped.version > again.version
    with pytest.raises(ConfigError, match="known tasks: box"):
        session.reset("nope", 0)
    with pytest.raises(ConfigError):
        session.step(0)


def test_operator_goals_move_the_box_and_show_in_snapshots(session: LiveSession) -> None:
    start = session.reset("box", 0).frame.x_o[0]
    goal = start + [0.1, 0.0, 0.0]
    snap = session.set_operator_goals({"ff": goal.tolist()})
    np.testing.assert_array_equal(snap.operator_goals["ff"], goal)
    end = session.step(100)  # 2 s
    assert end.frame.x_o[0, 0] - start[0] > 0.03
    np.testing.assert_array_equal(end.operator_goals["ff"], goal)  # the goal, not the tip
    with pytest.raises(ConfigError):
        session.set_operator_goals({"ff": [0, float("nan"), 0]})
    with pytest.raises(ConfigError, match="exactly the fingers ff"):
        session.set_operator_goals({"th": [0, 0, 0]})


def test_play_runs_in_real_time_and_pause_stops(session: LiveSession) -> None:
    session.reset("box", 0)
    t0 = time.perf_counter()
    session.play()
    time.sleep(0.5)
    snap = session.pause()
    wall = time.perf_counter() - t0
    assert snap.playing is False
    assert 0.5 * wall < snap.sim_time < 1.2 * wall + 0.05
    time.sleep(0.1)
    assert session.snapshot().sim_time == snap.sim_time


def test_readers_wait_for_new_snapshots_from_other_threads(session: LiveSession) -> None:
    session.reset("box", 0)
    session.play()
    seen: list[int] = []

    def reader() -> None:
        version = 0
        for _ in range(5):
            version = session.wait_snapshot(version, timeout=2).version
            seen.append(version)

    threads = [threading.Thread(target=reader) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(5)
    session.pause()
    assert len(seen) == 15 and all(v > 0 for v in seen)


def test_kinesthetic_recording_round_trip(session: LiveSession, data_dir: Path) -> None:
    session.reset("box", 1)
    session.set_operator_goals({"ff": [0.2, 0.0, 0.05]})
    snap = session.start_recording()
    assert snap.recording_id is not None
    session.step(50)  # 1 s of sim time, recorded at 30 Hz
    with pytest.raises(ConfigError, match="success, partial, failure"):
        session.stop_recording(success="great")
    assert session.snapshot().recording_id == snap.recording_id  # still recording
    done = session.stop_recording(success="partial")
    path = done.path
    assert path == data_dir / "box" / f"{snap.recording_id}.mcap"
    assert done.label == "partial" and "the task judged success" in done.reason
    with RecordingReader(path, validate=True) as rec:
        assert rec.meta.stage == "kinesthetic" and rec.meta.success == "partial"
        assert rec.meta.outcome_reason == done.reason
        assert abs(len(rec.times) - 31) <= 1 and rec.times[-1] == pytest.approx(1.0, abs=0.021)
        assert np.all(np.diff(rec.times) > 0.02 - 1e-9)
        assert "operator" in rec.arrays()
    with pytest.raises(ConfigError, match="not recording"):
        session.stop_recording()


def test_recordings_are_labelled_with_the_tasks_outcome(session: LiveSession) -> None:
    session.reset("box", 0)
    session.start_recording()
    session.step(5)
    still = session.stop_recording()  # the box has not moved
    assert (still.label, still.reason) == ("failure", "box moved 0 mm")
    assert session.snapshot().last_recording == still
    session.set_operator_goals({"ff": [0.3, 0.0, 0.05]})
    session.start_recording()
    session.step(100)
    ended = session.reset("box", 0).last_recording  # a reset ends (and judges) it too
    assert ended is not None and ended.label == "success"
    with RecordingReader(ended.path) as rec:
        assert rec.meta.success == "success" and rec.meta.outcome_reason == ended.reason


def test_without_an_adapter_every_command_is_unavailable(data_dir: Path) -> None:
    s = LiveSession(None, data_dir)
    s.start()
    with pytest.raises(LiveUnavailableError, match="live session unavailable"):
        s.reset("box", 0)
    assert s.snapshot().available is False
    s.stop()


def test_live_routes(client_factory) -> None:
    client = client_factory(live_adapter=BoxAdapter)
    assert client.post("/api/live/reset", json={"task": "box", "seed": 2}).json()["task"] == "box"
    assert client.post("/api/live/reset", json={"task": "nope"}).status_code == 422
    client.put("/api/live/operator", json={"points": {"ff": [0.1, 0, 0.05]}})
    assert (
        client.put("/api/live/operator", json={"points": {"ff": [0, 0, "nan"]}}).status_code == 422
    )
    rec = client.post("/api/live/recording/start").json()["recording_id"]
    state = client.post("/api/live/step", json={"n": 25}).json()
    assert state["sim_time"] == pytest.approx(0.5) and abs(state["frames_recorded"] - 16) <= 1
    stored = client.post("/api/live/recording/stop", json={}).json()
    assert stored["id"] == rec and stored["task"] == "box" and stored["stage"] == "kinesthetic"
    assert stored["label"] in ("success", "failure") and stored["outcome_reason"].startswith("box")
    state = client.get("/api/live").json()
    assert state["operator_goals"] == {"ff": [0.1, 0, 0.05]} and state["script_running"] is False
    assert client.post("/api/live/play").json()["playing"] is True
    assert client.post("/api/live/pause").json()["playing"] is False


def test_live_routes_without_adapter_are_409(client) -> None:
    assert client.get("/api/live").json()["available"] is False
    r = client.post("/api/live/reset", json={"task": "box", "seed": 0})
    assert r.status_code == 409 and "live session unavailable" in r.json()["detail"]


def test_the_task_adapter_drives_a_real_task(data_dir: Path) -> None:
    """The binding `dexforce serve` installs: the task suite behind the same session."""
    from server.live_task import TaskLiveAdapter

    session = LiveSession(TaskLiveAdapter, data_dir)
    session.start()
    try:
        snap = session.reset("slide_cube", 0)
        assert snap.fingers == ("ff",) and snap.frame is not None
        session.start_recording()
        session.step(4)
        done = session.stop_recording()
        assert done.label == "failure" and "cube moved" in done.reason  # untouched
        with RecordingReader(done.path, validate=True) as rec:
            assert rec.meta.task == "slide_cube" and len(rec.times) >= 2
        scripted = session.run_script()
        assert scripted.playing is True and scripted.script_running is True
        session.pause()
    finally:
        session.stop()


def test_record_demo_route(client_factory) -> None:
    from server.live_task import TaskLiveAdapter

    client = client_factory(live_adapter=TaskLiveAdapter)
    assert client.post("/api/live/demo", json={"task": "slide_cube", "seed": -1}).status_code == 422
    state = client.post("/api/live/demo", json={"task": "slide_cube", "seed": 0}).json()
    assert state["demo_running"] and state["recording_id"] and state["warning"] is None
    for _ in range(20):  # 5 s of sim time, stepped rather than waited for
        if client.post("/api/live/step", json={"n": 60}).json()["recording_id"] is None:
            break
    state = client.get("/api/live").json()
    assert not state["demo_running"] and state["last_recording"]["label"] == "success"
    stored = client.get(f"/api/recordings/slide_cube/{state['last_recording']['id']}").json()
    assert stored["stage"] == "kinesthetic" and stored["duration"] == pytest.approx(5.0, abs=0.05)
