"""What someone who opens the studio for the first time sees: a ready scene, where to
start, and forms that follow the loaded recording's task."""

from __future__ import annotations

from ui_testlib import DEMO, TASK, eventually

from dexforce_core.tasks import task_names


def test_the_page_opens_on_the_ready_slide_cube_scene(studio):
    assert "Start here" in studio.start_here.content and "Record demo" in studio.start_here.content
    snap = eventually(lambda: studio.services.live.snapshot(), what="the live scene")
    assert snap.task == "slide_cube" and not snap.playing
    assert studio.mode == "live"
    eventually(lambda: studio.scene.mj_scene is not None, what="the hand and cube drawn")
    eventually(lambda: studio.scene.tips["ff"].visible, what="the fingertip overlay")
    assert studio.live.task.value == "slide_cube" and studio.training.task.value == "slide_cube"


def test_forms_follow_the_loaded_recordings_task(studio):
    other = next(t for t in task_names() if t != TASK)
    studio.training.task.value = other
    studio.live.task.value = other
    studio.load_recording(TASK, DEMO)
    assert studio.training.task.value == TASK and studio.live.task.value == TASK
