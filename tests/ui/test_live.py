"""Live teaching through the page: the drag round trip, the scripted operator, recording."""

from __future__ import annotations

import numpy as np
import pytest
from ui_testlib import TASK, eventually

from dexforce_core.recording import RecordingReader


def test_dragging_a_handle_moves_the_finger(studio, probe):
    probe.set_gui(studio.live.task, TASK)
    eventually(lambda: studio.live.task.value == TASK, what="the task chosen")
    # Reset here, not by a click: viser runs a click's callback on a thread pool, so on a
    # busy machine a clicked reset could land after the drag below and put the goal back
    # on the tip (the button itself is clicked in test_fields and the tests below).
    studio.live.reset()
    gizmo = eventually(lambda: studio.live.gizmos.get("ff"), what="the ff gizmo")
    start = eventually(lambda: studio.services.live.snapshot().frame, what="a live frame").x_o[0]
    eventually(lambda: np.allclose(gizmo.position, start, atol=1e-6), what="gizmo on the tip")
    probe.set_gui(studio.live.run_buttons, "▶ run")
    goal = start + np.array([0.0, 0.0, 0.02])  # lift the fingertip 2 cm
    probe.drag("/live/operator/ff", tuple(goal))
    eventually(
        lambda: np.allclose(studio.services.live.snapshot().operator_goals["ff"], goal, atol=1e-9),
        what="the operator goal at the dragged position",
    )
    eventually(
        lambda: studio.services.live.snapshot().frame.x_o[0, 2] > start[2] + 0.015,
        timeout=5,
        what="the fingertip to follow the goal",
    )
    tip = studio.services.live.snapshot().frame.x_o[0]
    eventually(  # the page shows it: the blue sphere is drawn where the sim's tip is
        lambda: np.linalg.norm(studio.scene.tips["ff"].position - tip) < 0.01, what="scene"
    )
    assert studio.mode == "live"


def test_scripted_operator_runs_and_records_a_demo(studio, probe):
    probe.set_gui(studio.live.task, TASK)
    probe.click(studio.live.reset_button)
    eventually(lambda: studio.services.live.snapshot().task == TASK, what="reset")
    probe.set_gui(studio.live.record_buttons, "● record")
    probe.click(studio.live.script_button)
    live = studio.services.live
    eventually(lambda: live.snapshot().script_running, what="the script")
    eventually(lambda: "scripted operator" in studio.live.status.content, what="status")
    eventually(lambda: live.snapshot().sim_time > 1.5, timeout=5, what="1.5 s")
    probe.set_gui(studio.live.run_buttons, "pause")  # mid-push: the goal leads the tip
    snap = eventually(lambda: (s := live.snapshot()).script_running and not s.playing and s)
    goal, tip = snap.operator_goals["ff"], snap.frame.x_o[0]
    eventually(  # the gizmo sits on the script's goal, not on the fingertip
        lambda: np.allclose(studio.live.gizmos["ff"].position, goal, atol=1e-6), what="gizmo"
    )
    assert np.linalg.norm(goal - tip) > 1e-4
    probe.set_gui(studio.live.record_buttons, "■ stop")
    made = eventually(
        lambda: [
            i
            for i in studio.services.store.list(task=TASK, stage="kinesthetic")
            if i.meta.extra.get("operator") == "live"
        ],
        what="the live recording",
    )
    assert made[0].duration > 1.0
    with RecordingReader(studio.services.store.path(TASK, made[0].id)) as rec:
        assert "init" in rec.meta.extra  # replayable by Stage 2
        assert "operator" in rec.arrays()
        label, reason = rec.meta.success, rec.meta.outcome_reason
    assert label in ("success", "partial", "failure") and reason  # judged by the task
    eventually(  # the status line says how the task judged it
        lambda: f"{made[0].id}: {label} ({reason})" in studio.live.status.content,
        what="the outcome in the status line",
    )
    eventually(  # and loads it
        lambda: studio.mode == "recording" and studio.playback.primary.id == made[0].id,
        what="the new recording loaded",
    )
    eventually(lambda: any(made[0].id in o for o in studio.recordings.pick.options), what="listed")


def test_pausing_says_paused_in_the_status_and_the_timeline(studio, probe):
    live = studio.services.live
    probe.set_gui(studio.live.task, TASK)
    probe.click(studio.live.reset_button)
    eventually(lambda: live.snapshot().task == TASK, what="reset")
    for _ in range(3):  # the pause lands at a random point of the chart's 10 Hz cadence
        probe.set_gui(studio.live.run_buttons, "▶ run")
        eventually(lambda: "running" in studio.live.status.content, what="running")
        live.pause()  # as POST /api/live/pause does
        eventually(lambda: "paused" in studio.live.status.content, timeout=3, what="paused")
        eventually(lambda: "paused" in studio.timeline.readout.content, timeout=3, what="header")
        assert not live.snapshot().playing


def test_record_demo_makes_a_whole_demo_and_loads_it(studio, probe):
    probe.set_gui(studio.live.task, TASK)
    probe.set_gui(studio.live.seed.input, "3")
    probe.click(studio.live.demo_button)
    live = studio.services.live
    eventually(lambda: live.snapshot().demo_running, what="the demo to start")
    assert live.snapshot().seed == 3 and live.snapshot().warning is None
    eventually(lambda: "recording demo" in studio.live.status.content, what="status")
    pb = eventually(  # about 5 s of real time, then it is loaded by itself
        lambda: studio.playback if studio.mode == "recording" else None, timeout=30, what="load"
    )
    demo = pb.primary
    assert demo.stage == "kinesthetic" and demo.meta.seed == 3
    assert demo.meta.success == "success" and demo.meta.extra["operator"] == "live"
    assert demo.t[-1] - demo.t[0] == pytest.approx(5.0, abs=0.05)
    eventually(lambda: "success" in studio.timeline.readout.content, what="label shown")


def test_recording_mid_press_is_flagged(studio, probe):
    live = studio.services.live
    live.reset(TASK, 0)
    live.run_script()
    eventually(lambda: live.snapshot().frame.f[0] @ live.snapshot().frame.f[0] > 1.0, timeout=10)
    probe.set_gui(studio.live.record_buttons, "● record")
    eventually(lambda: "starts in contact" in studio.live.status.content, what="the warning")
    live.stop_recording()
