"""/api/live: the live simulation session (409 "live session unavailable" without an adapter)."""

from __future__ import annotations

from fastapi import APIRouter

from server.deps import LiveDep, StoreDep
from server.live_types import LiveSnapshot
from server.schemas import (
    LiveRecordingOut,
    LiveResetIn,
    LiveStateOut,
    LiveStepIn,
    OperatorIn,
    RecordingOut,
    StopRecordingIn,
)
from server.store import seconds

router = APIRouter(prefix="/live", tags=["live"])


def _state(snap: LiveSnapshot) -> LiveStateOut:
    frame, goals, last = snap.frame, snap.operator_goals, snap.last_recording
    return LiveStateOut(
        available=snap.available,
        task=snap.task,
        seed=snap.seed,
        fingers=list(snap.fingers),
        sim_time=seconds(snap.sim_time),
        playing=snap.playing,
        recording_id=snap.recording_id,
        frames_recorded=snap.frames_recorded,
        script_running=snap.script_running,
        x_o=None if frame is None else frame.x_o.tolist(),
        f=None if frame is None else frame.f.tolist(),
        operator_goals=None if goals is None else {k: g.tolist() for k, g in goals.items()},
        error=snap.error,
        warning=snap.warning,
        demo_running=snap.demo_running,
        last_recording=None
        if last is None
        else LiveRecordingOut(
            task=last.path.parent.name, id=last.path.stem, label=last.label, reason=last.reason
        ),
    )


@router.get("", response_model=LiveStateOut)
def live_state(live: LiveDep) -> LiveStateOut:
    return _state(live.snapshot())


@router.post("/reset", response_model=LiveStateOut)
def live_reset(body: LiveResetIn, live: LiveDep) -> LiveStateOut:
    """Load a task at the initial configuration of `seed`, paused."""
    return _state(live.reset(body.task, body.seed))


@router.post("/play", response_model=LiveStateOut)
def live_play(live: LiveDep) -> LiveStateOut:
    return _state(live.play())


@router.post("/pause", response_model=LiveStateOut)
def live_pause(live: LiveDep) -> LiveStateOut:
    return _state(live.pause())


@router.post("/step", response_model=LiveStateOut)
def live_step(body: LiveStepIn, live: LiveDep) -> LiveStateOut:
    return _state(live.step(body.n))


@router.put("/operator", response_model=LiveStateOut)
def live_operator(body: OperatorIn, live: LiveDep) -> LiveStateOut:
    """Set the fingertip goals (m, world) of every active finger; ends a running script.

    `points` are where the fingertips should go, not the operator's grip points."""
    return _state(live.set_operator_goals({k: list(v) for k, v in body.points.items()}))


@router.post("/script", response_model=LiveStateOut)
def live_script(live: LiveDep) -> LiveStateOut:
    """Run the task's scripted operator from the current state (and play)."""
    return _state(live.run_script())


@router.post("/demo", response_model=LiveStateOut)
def live_demo(body: LiveResetIn, live: LiveDep) -> LiveStateOut:
    """Record demo: reset `task` at `seed`, record the scripted operator, stop once it has
    settled. Returns at once; the result is `last_recording` of GET /api/live."""
    return _state(live.record_demo(body.task, body.seed))


@router.post("/recording/start", response_model=LiveStateOut)
def live_record_start(live: LiveDep) -> LiveStateOut:
    """Start recording now; `warning` says when the first frame is already in contact."""
    return _state(live.start_recording())


@router.post("/recording/stop", response_model=RecordingOut)
def live_record_stop(body: StopRecordingIn, live: LiveDep, store: StoreDep) -> RecordingOut:
    """Finish the kinesthetic recording; returns the stored recording.

    Its `label` is `success` if given, else the outcome the task judges now;
    `outcome_reason` says why."""
    path = live.stop_recording(body.success).path
    return RecordingOut.from_info(store.info(path.parent.name, path.stem))
