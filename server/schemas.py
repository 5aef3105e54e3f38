"""Request and response models of the REST API (what /docs shows).

Requests are strict (`extra="forbid"`, finite numbers); responses are built from the
services' dataclasses with the `from_*` constructors. Job request bodies are built per
registered job kind in `server.routes.jobs`.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from dexforce_core.kinds import OutcomeLabel as Label
from server.jobdb import JobRecord, JobState
from server.store import RecordingInfo

Seconds = Annotated[float, Field(ge=0, le=1e6, allow_inf_nan=False)]


def _time(t: float) -> datetime:
    return datetime.fromtimestamp(t, UTC)


def _maybe_time(t: float | None) -> datetime | None:
    return None if t is None else _time(t)


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Health(BaseModel):
    status: Literal["ok"] = "ok"
    version: str
    jobs_active: int
    live_available: bool


class TaskOut(BaseModel):
    name: str
    fingers: list[str]
    description: str
    success: str = ""
    partial: str = ""
    variants: list[str]


class RecordingMetaOut(BaseModel):
    task: str
    seed: int
    stage: str
    fingers: list[str]
    rate_hz: float
    timestep: float
    k_p: float
    k_v: float
    k_f: float | None
    source_id: str | None
    success: str | None
    outcome_reason: str | None
    software_version: str
    extra: dict[str, Any]


class RecordingOut(BaseModel):
    task: str
    id: str
    stage: str
    label: str = Field(description="success, partial, failure or unlabelled")
    outcome_reason: str | None = Field(None, description="why the label was given")
    seed: int
    source_id: str | None
    k_f: float | None
    n_frames: int
    duration: float = Field(description="s")
    size_bytes: int
    modified: datetime
    has_images: bool

    @classmethod
    def from_info(cls, info: RecordingInfo) -> RecordingOut:
        m = info.meta
        return cls(
            task=info.task,
            id=info.id,
            stage=m.stage,
            label=info.label,
            outcome_reason=m.outcome_reason,
            seed=m.seed,
            source_id=m.source_id,
            k_f=m.k_f,
            n_frames=info.n_frames,
            duration=info.duration,
            size_bytes=info.size_bytes,
            modified=_time(info.mtime),
            has_images=info.has_images,
        )


class EventOut(BaseModel):
    t0: float
    t1: float
    label: str
    notes: str
    kind: str


class FidelityFiguresOut(BaseModel):
    rms_error_n: float | None = Field(
        description="RMS of |f_replay - f_demo| over the frames where either is in contact, N"
    )
    rel_error: float | None = Field(description="rms_error_n / RMS |f_demo| over those frames")
    contact_iou: float | None = Field(
        description="intersection over union of the contact frames (|f| > 0.55 N)"
    )
    peak_ratio: float | None = Field(description="max |f_replay| / max |f_demo|")
    contact_frames: int = Field(description="frames where either is in contact")


class FidelityOut(BaseModel):
    """A replay's force fidelity against its demo, per finger and pooled, on the common
    time grid; `available` false with the `reason` when the demo cannot be compared."""

    available: bool
    reason: str | None = None
    rate_hz: float | None = None
    n_frames: int | None = None
    duration_s: float | None = None
    overall: FidelityFiguresOut | None = None
    fingers: dict[str, FidelityFiguresOut] | None = None

    @classmethod
    def from_report(cls, report: dict[str, Any]) -> FidelityOut:
        try:
            return cls.model_validate(report)
        except ValidationError:  # e.g. hand-edited metadata: say so, never a 500
            return cls(available=False, reason="the stored fidelity report is malformed")


class RecordingDetail(RecordingOut):
    meta: RecordingMetaOut
    events: list[EventOut]
    fidelity: FidelityOut | None = Field(
        None, description="replays only: force fidelity against the source demo"
    )


class EventIn(_In):
    t0: Seconds
    t1: Seconds
    label: str = Field(min_length=1, max_length=200)
    notes: str = Field("", max_length=10_000)

    @model_validator(mode="after")
    def _ordered(self) -> EventIn:
        if self.t1 < self.t0:
            raise ValueError(f"t1={self.t1} must be >= t0={self.t0}")
        return self


class AnnotateIn(_In):
    """Labels to write into the recording; omitted fields are left as they are."""

    success: Label | None = None
    notes: str | None = Field(None, max_length=10_000)
    trim: tuple[Seconds, Seconds] | None = Field(None, description="(t0, t1) s to keep")
    events: list[EventIn] = Field(default_factory=list, max_length=1000)

    @model_validator(mode="after")
    def _trim_ordered(self) -> AnnotateIn:
        if self.trim is not None and self.trim[1] < self.trim[0]:
            raise ValueError(f"trim end {self.trim[1]} must be >= start {self.trim[0]}")
        return self


class FramesOut(BaseModel):
    """Decimated per-frame arrays: t (N,) s; x_o m, f N, moment N m (N, n, 3); contact (N, n)."""

    fingers: list[str]
    t: list[float]
    x_o: list[list[list[float]]]
    f: list[list[list[float]]]
    moment: list[list[list[float]]]
    contact: list[list[bool]]
    targets: list[list[list[float]]] | None = None
    operator: list[list[list[float]]] | None = None


class TargetsOut(BaseModel):
    """x_f = x_o + k_f f (m, world), (N, n, 3), at the times t (N,) s."""

    fingers: list[str]
    k_f: float
    t: list[float]
    targets: list[list[list[float]]]


class JobOut(BaseModel):
    id: str
    kind: str
    state: JobState
    progress: float = Field(ge=0, le=1)
    message: str
    params: dict[str, Any]
    result: dict[str, Any] | None
    created: datetime
    started: datetime | None
    finished: datetime | None

    @classmethod
    def from_record(cls, job: JobRecord) -> JobOut:
        return cls(
            id=job.id,
            kind=job.kind,
            state=job.state,
            progress=job.progress,
            message=job.message,
            params=job.params,
            result=job.result,
            created=_time(job.created),
            started=_maybe_time(job.started),
            finished=_maybe_time(job.finished),
        )


class JobKindOut(BaseModel):
    name: str
    description: str
    params_schema: dict[str, Any]


class LiveStateOut(BaseModel):
    available: bool
    task: str | None
    seed: int | None
    fingers: list[str]
    sim_time: float
    playing: bool
    recording_id: str | None
    frames_recorded: int
    script_running: bool = False
    x_o: list[list[float]] | None = Field(None, description="(n, 3) m, world")
    f: list[list[float]] | None = Field(None, description="(n, 3) N, world")
    operator_goals: dict[str, list[float]] | None = Field(
        None, description="finger name -> fingertip goal (x, y, z) m, world"
    )
    error: str | None
    warning: str | None = Field(None, description="what is wrong with the recording in progress")
    demo_running: bool = Field(False, description="a Record demo is running (POST /live/demo)")
    last_recording: LiveRecordingOut | None = Field(None, description="the last one finished")


class LiveRecordingOut(BaseModel):
    task: str
    id: str
    label: str
    reason: str


class LiveResetIn(_In):
    task: str = Field(pattern=r"^[A-Za-z0-9_-]{1,64}$")
    seed: int = Field(0, ge=0, le=2**31 - 1)


class LiveStepIn(_In):
    n: int = Field(1, ge=1, le=1000)


Point = tuple[
    Annotated[float, Field(allow_inf_nan=False, ge=-10, le=10)],
    Annotated[float, Field(allow_inf_nan=False, ge=-10, le=10)],
    Annotated[float, Field(allow_inf_nan=False, ge=-10, le=10)],
]


class OperatorIn(_In):
    points: dict[str, Point] = Field(
        description="finger name -> fingertip goal (x, y, z) m, world", max_length=8
    )


class StopRecordingIn(_In):
    success: Label | None = None
