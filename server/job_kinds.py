"""Job kinds: a typed parameter model, the function that runs, and how to call it.

A `JobKind` turns validated parameters into the keyword arguments of a library
function named by import path, resolved inside the worker (so the API process never
imports torch); a path this installation cannot import fails the job with "... is not
available in this installation".

Keyword arguments each built-in kind passes (every function also gets `progress`);
`out_dir` is the data dir, under which recordings go to `<task>/<id>.mcap` (where the
store lists them):
- collect  `dexforce_core.pipeline:collect(task, n, seed, out_dir, variant)`
- replay   `dexforce_core.pipeline:replay_job(out_dir, recording | recordings, k_f, targets,
           images)`: one recording (the single replay's result) or many in parallel
           (per-recording outcomes); `task` + `label` select a task's kinesthetic demos
- sweep    `dexforce_core.pipeline:sweep(recording, workers, step)`
- recommend `dexforce_core.pipeline:recommend(task, data_dir, n, step, variant, workers)`:
           the task's demos under the data dir; cached in `<task>/recommend.json`
- train    `dexforce_core.learn.runs:train_policy(recordings, out_dir, observation, action,
           epochs, seed, resume, size, batch_size, goal, nproc, precision)`:
           recordings = Stage-2 paths, out_dir = policies/<run>
- evaluate `dexforce_core.learn.runs:evaluate(checkpoint, out_dir, n, variant, seed)`:
           checkpoint = the run folder policies/<run>, out_dir = the data dir
- export   `dexforce_core.interop.export:export(format, recordings, out, fps, action, images,
           video_codec, strict, overwrite)`: recordings = paths (the named ones, or the
           task's matching stage and label), out = exports/<name> (<name>.zarr for zarr)
- import   `dexforce_core.interop.ros2_import:import_bag(source, out_dir, map, preset, task,
           stage, variant, source_id, source_name, delete_source=True)`: source = a bag
           staged by `server.imports` (POST /api/recordings/import), deleted afterwards

A replay or sweep of a recording that cannot be replayed in simulation (a ROS 2 import
without a task) is refused when submitted, with the reason and what to do.
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

from dexforce_core.constants import FRAME_HZ, K_F_DEFAULT, RECOMMEND_K_F_STEP
from dexforce_core.control import K_F_RANGE, check_k_f
from dexforce_core.errors import ConfigError, NotFoundError
from dexforce_core.interop.ros2_map import load_map
from dexforce_core.kinds import (
    Action,
    ExportFormat,
    ImportStage,
    ModelSize,
    Observation,
    Ros2Preset,
    Stage,
    TargetKind,
    VideoCodec,
)
from dexforce_core.pipeline.sweep import K_F_STEP as K_F_SWEEP_STEP
from dexforce_core.policy_runs import has_checkpoint
from dexforce_core.recording import catalog, read_meta
from dexforce_core.recording.catalog import LabelFilter
from server.paths import NAME_PATTERN, existing_recording, export_dir, policy_dir, staged_import

log = logging.getLogger(__name__)

Name = Annotated[str, Field(pattern=NAME_PATTERN, description="1-64 letters, digits, _ or -")]
Seed = Annotated[int, Field(ge=0, le=2**31 - 1)]


def known_tasks() -> dict[str, tuple[str, ...]]:
    """Registered task name -> its variants; empty while the task suite cannot be imported."""
    try:
        from dexforce_core.tasks import list_tasks

        return {t.name: tuple(t.variants) for t in list_tasks()}
    except ImportError:  # a broken or absent task suite: no tasks, said loudly in the log
        log.exception("the task registry cannot be loaded")
        return {}


def _known_task(name: str) -> str:
    known = known_tasks()
    if name not in known:
        raise ValueError(
            f"unknown task {name!r}; known tasks: {', '.join(known) or 'none registered'}"
        )
    return name


def _k_f(value: float) -> float:
    try:
        return check_k_f(value)
    except ConfigError as exc:
        raise ValueError(str(exc)) from None


TaskName = Annotated[str, Field(pattern=NAME_PATTERN), AfterValidator(_known_task)]
KF = Annotated[
    float,
    Field(ge=K_F_RANGE[0], le=K_F_RANGE[1], allow_inf_nan=False, description="m/N"),
    AfterValidator(_k_f),
]


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RecordingRef(_Params):
    """A stored recording, by name: `<data_dir>/<task>/<id>.mcap`."""

    task: Name
    id: Name


class CollectParams(_Params):
    """Stage 1: `n` scripted kinesthetic demos of `task` from seeds `seed`, `seed+1`, ..."""

    task: TaskName
    n: int = Field(1, ge=1, le=1000)
    seed: Seed = 0
    variant: Name = "default"

    @model_validator(mode="after")
    def _known_variant(self) -> CollectParams:
        _check_variant(self.task, self.variant)
        return self


def _check_variant(task: str, variant: str) -> None:
    variants = known_tasks().get(task, ())
    if variant not in variants:
        allowed = ", ".join(variants)
        raise ValueError(f"unknown variant {variant!r} of {task}; allowed: {allowed}")


class ReplayParams(_Params):
    """Stage 2: replay demos' targets with the impedance controller: one `recording`, a
    list of `recordings`, or every kinesthetic recording of `task` (with `label`, only
    those labelled so); many are replayed in parallel."""

    recording: RecordingRef | None = None
    recordings: list[RecordingRef] | None = Field(None, min_length=1, max_length=10_000)
    task: TaskName | None = None
    label: LabelFilter | None = Field(None, description="with task: only demos labelled so")
    k_f: KF = K_F_DEFAULT
    targets: TargetKind = "force_informed"
    images: bool = False

    @model_validator(mode="after")
    def _one_selection(self) -> ReplayParams:
        given = [n for n in ("recording", "recordings", "task") if getattr(self, n) is not None]
        if len(given) != 1:
            raise ValueError(
                f"give exactly one of recording, recordings or task (got {given or 'none'})"
            )
        if self.label is not None and self.task is None:
            raise ValueError("label filters the demos of a task: give task too")
        return self


class SweepParams(_Params):
    """The k_f sensitivity sweep of one demo; `workers` None = all the backend's CPUs."""

    recording: RecordingRef
    workers: int | None = Field(None, ge=1, le=256)
    step: float = Field(
        K_F_SWEEP_STEP, ge=1e-5, le=0.01, allow_inf_nan=False,
        description="m/N between replayed k_f values (the paper's 0.0001; coarser is quicker)",
    )  # fmt: skip


class RecommendParams(_Params):
    """A recommended k_f for `task` from up to `n` of its successful demos (cached)."""

    task: TaskName
    n: int = Field(10, ge=1, le=1000, description="demos to sweep (the first by id)")
    step: float = Field(
        RECOMMEND_K_F_STEP, ge=0.0001, le=0.005, allow_inf_nan=False, description="k_f step, m/N"
    )
    variant: Name = "default"
    workers: int | None = Field(None, ge=1, le=256)

    @model_validator(mode="after")
    def _known_variant(self) -> RecommendParams:
        _check_variant(self.task, self.variant)
        return self


class TrainParams(_Params):
    """Train a policy on Stage-2 recordings of `task` (all of them unless `recordings`)."""

    task: TaskName
    recordings: list[Name] | None = Field(None, max_length=10_000)
    observation: Observation = "state_ft"
    action: Action = "force_informed"
    epochs: int = Field(100, ge=1, le=100_000)
    seed: Seed = 0
    run: Name | None = Field(None, description="policy run name; new one when omitted")
    resume: bool = False
    size: ModelSize = Field(
        "small",
        description="U-Net widths: tiny (tests), small (64/128/256, CPU), paper (256/512/1024)",
    )
    batch_size: int = Field(64, ge=1, le=4096)
    goal: bool = Field(
        True, description="state variants observe the task's goal marker, as the image does"
    )
    nproc: int = Field(1, ge=1, le=64, description="data-parallel ranks (torchrun): GPUs or CPUs")
    precision: Literal["fp32", "bf16"] = Field("fp32", description="bf16: autocast on GPUs")


class EvaluateParams(_Params):
    """Closed-loop rollouts of the policy `run` from `n` fixed initial configurations."""

    run: Name
    n: int = Field(30, ge=1, le=1000)
    variant: Name = "default"
    seed: Seed = Field(10_000, description="first initial-configuration seed (demos use 0..N)")


class ExportParams(_Params):
    """Export recordings as a dataset in `<data_dir>/exports/<name>`: the named
    `recordings`, else those of `task` whose metadata matches `stage` and `label`."""

    format: ExportFormat
    task: TaskName | None = None
    stage: Stage | None = "replay"
    label: LabelFilter | None = None
    recordings: list[RecordingRef] | None = Field(None, min_length=1, max_length=10_000)
    name: Name | None = Field(None, description="output folder; new one when omitted")
    fps: int = Field(30, ge=1, le=30, description="a divisor of 30 Hz, e.g. 30 or 10")
    action: Action = "force_informed"
    images: bool = Field(True, description="wrist images (LeRobot video, zarr data/img)")
    video_codec: VideoCodec = "av1"
    strict: bool = Field(False, description="refuse if a recording fails its integrity check")
    overwrite: bool = False

    @model_validator(mode="after")
    def _something_selected(self) -> ExportParams:
        if self.recordings is None and self.task is None:
            raise ValueError("name the recordings, or a task whose recordings to export")
        if FRAME_HZ % self.fps:
            raise ValueError(f"fps={self.fps} does not divide {FRAME_HZ:g} Hz; e.g. 30 or 10")
        return self


class ImportParams(_Params):
    """Import a ROS 2 bag staged by POST /api/recordings/import as a recording (see
    `dexforce import`): a map (JSON object) and/or a preset, and for a sim task its name."""

    upload: Name
    filename: str | None = Field(None, max_length=255, description="the uploaded file's name")
    map: dict[str, Any] | None = Field(None, description="the ROS 2 map (README: ROS 2)")
    preset: Ros2Preset | None = None
    task: TaskName | None = Field(None, description="the sim task the demo shows")
    variant: Name = "default"
    stage: ImportStage = "kinesthetic"
    source_id: Name | None = Field(None, description="replay: the demo whose targets ran")

    @model_validator(mode="after")
    def _map_or_preset(self) -> ImportParams:
        if self.map is None and self.preset is None:
            raise ValueError("give a map or a preset")
        if self.task is not None and self.variant not in known_tasks().get(self.task, ()):
            raise ValueError(f"unknown variant {self.variant!r} of {self.task}")
        return self


@dataclass(frozen=True)
class JobContext:
    """What `prepare` may consult: the data dir and a lister of stored recordings."""

    data_dir: Path
    recordings: Callable[[str, str], list[Path]]
    """(task, stage) -> paths of the stored recordings of that task and stage."""


Prepare = Callable[[Any, JobContext], dict[str, Any]]


@dataclass(frozen=True)
class JobKind:
    """What `POST /api/jobs` can run: name, parameter model, function path, kwargs builder."""

    name: str
    params: type[BaseModel]
    fn_path: str
    prepare: Prepare
    description: str = ""


class JobKinds:
    """Registry of job kinds by name."""

    def __init__(self, kinds: tuple[JobKind, ...] = ()) -> None:
        self._kinds: dict[str, JobKind] = {}
        for kind in kinds:
            self.register(kind)

    def register(self, kind: JobKind) -> JobKind:
        self._kinds[kind.name] = kind
        return kind

    def get(self, name: str) -> JobKind:
        try:
            return self._kinds[name]
        except KeyError:
            raise ConfigError(
                f"unknown job kind {name!r}; allowed: {', '.join(self._kinds)}"
            ) from None

    def __iter__(self) -> Iterator[JobKind]:
        return iter(self._kinds.values())


def _recording(data_dir: Path, ref: RecordingRef) -> Path:
    try:
        return existing_recording(data_dir, ref.task, ref.id)
    except NotFoundError as exc:
        raise ConfigError(str(exc)) from None  # a bad reference in a request body: 422


def _collect(p: CollectParams, ctx: JobContext) -> dict[str, Any]:
    return {"task": p.task, "n": p.n, "seed": p.seed, "out_dir": ctx.data_dir, "variant": p.variant}


def _replayable(data_dir: Path, ref: RecordingRef) -> Path:
    from dexforce_core.pipeline.files import check_replayable  # the sim stack, once needed

    path = _recording(data_dir, ref)
    check_replayable(read_meta(path), f"{ref.task}/{ref.id}")
    return path


def _replay(p: ReplayParams, ctx: JobContext) -> dict[str, Any]:
    chosen: dict[str, Any]
    if p.recording is not None:
        chosen = {"recording": _replayable(ctx.data_dir, p.recording)}
    elif p.recordings is not None:
        chosen = {"recordings": [_replayable(ctx.data_dir, r) for r in p.recordings]}
    else:
        task = str(p.task)
        found = catalog.find(ctx.data_dir, task, stage="kinesthetic", label=p.label)
        if not found:
            which = f" labelled {p.label}" if p.label else ""
            raise ConfigError(f"no kinesthetic recordings of {task}{which} to replay")
        chosen = {"recordings": found}
    return {**chosen, "out_dir": ctx.data_dir, "k_f": p.k_f, "targets": p.targets,
            "images": p.images}  # fmt: skip


def _sweep(p: SweepParams, ctx: JobContext) -> dict[str, Any]:
    return {
        "recording": _replayable(ctx.data_dir, p.recording),
        "workers": p.workers,
        "step": p.step,
    }


def _recommend(p: RecommendParams, ctx: JobContext) -> dict[str, Any]:
    if not ctx.recordings(p.task, "kinesthetic"):
        raise ConfigError(f"no kinesthetic demos of task {p.task!r} to recommend k_f from")
    fields = ("task", "n", "step", "variant", "workers")
    return {"data_dir": ctx.data_dir, **{f: getattr(p, f) for f in fields}}


def _train(p: TrainParams, ctx: JobContext) -> dict[str, Any]:
    if p.recordings is None:
        paths = ctx.recordings(p.task, "replay")
    else:
        paths = [_recording(ctx.data_dir, RecordingRef(task=p.task, id=r)) for r in p.recordings]
    if not paths:
        raise ConfigError(f"no Stage-2 (replay) recordings of task {p.task!r} to train on")
    run = p.run or f"{p.task}-{p.observation}-{uuid.uuid4().hex[:8]}"
    try:
        out = policy_dir(ctx.data_dir, run)
    except NotFoundError as exc:
        raise ConfigError(str(exc)) from None
    if p.resume and not out.is_dir():
        raise ConfigError(f"cannot resume policy run {run!r}: it does not exist")
    fields = (
        "observation", "action", "epochs", "seed", "resume", "size", "batch_size", "goal",
        "nproc", "precision",
    )  # fmt: skip
    return {"recordings": paths, "out_dir": out, **{f: getattr(p, f) for f in fields}}


def _evaluate(p: EvaluateParams, ctx: JobContext) -> dict[str, Any]:
    try:
        checkpoint = policy_dir(ctx.data_dir, p.run)
    except NotFoundError as exc:
        raise ConfigError(str(exc)) from None
    if not checkpoint.is_dir():
        raise ConfigError(f"no policy run {p.run!r} under policies/")
    if not has_checkpoint(checkpoint):
        raise ConfigError(
            f"policy run {p.run!r} has no checkpoint (its training ended before the first "
            "one); evaluate a run listed by the Train tab"
        )
    return {
        "checkpoint": checkpoint,
        "out_dir": ctx.data_dir,
        "n": p.n,
        "variant": p.variant,
        "seed": p.seed,
    }


def _export(p: ExportParams, ctx: JobContext) -> dict[str, Any]:
    from dexforce_core.interop.export import select
    from dexforce_core.interop.output import check_out

    if p.recordings is not None:
        by_task: dict[str, list[str]] = {}
        for ref in p.recordings:
            by_task.setdefault(ref.task, []).append(ref.id)
        if len(by_task) > 1:
            detail = "; ".join(f"{t}: {', '.join(ids)}" for t, ids in by_task.items())
            raise ConfigError(f"recordings of mixed tasks cannot form one dataset: {detail}")
        task = next(iter(by_task))
        paths = [_recording(ctx.data_dir, r) for r in p.recordings]
    else:
        task = str(p.task)
        paths = select(ctx.data_dir, task, stage=p.stage, label=p.label)
    name = p.name or f"{task}-{p.format}-{uuid.uuid4().hex[:8]}"
    try:
        out = export_dir(ctx.data_dir, name)
    except NotFoundError as exc:
        raise ConfigError(str(exc)) from None
    if p.format == "zarr" and out.suffix != ".zarr":
        out = out.with_name(out.name + ".zarr")
    check_out(out, p.overwrite)  # 422 now rather than a failed job
    fields = ("format", "fps", "action", "images", "video_codec", "strict", "overwrite")
    return {"recordings": paths, "out": out, **{f: getattr(p, f) for f in fields}}


def _import(p: ImportParams, ctx: JobContext) -> dict[str, Any]:
    load_map(p.map, p.preset)  # a bad map is a 422 now, not a failed job later
    source = staged_import(ctx.data_dir, p.upload)
    if not source.is_file():
        raise ConfigError(f"no staged upload {p.upload!r}; upload the bag again")
    return {
        "source": source,
        "out_dir": ctx.data_dir,
        "map": p.map,
        "preset": p.preset,
        "task": p.task,
        "stage": p.stage,
        "variant": p.variant,
        "source_id": p.source_id,
        "source_name": p.filename,
        "delete_source": True,
    }


def default_kinds() -> JobKinds:
    """The built-in kinds: collect, replay, sweep, recommend, train, evaluate, export,
    import."""
    return JobKinds(
        (
            JobKind(
                "collect",
                CollectParams,
                "dexforce_core.pipeline:collect",
                _collect,
                "Stage-1 demos",
            ),
            JobKind(
                "replay",
                ReplayParams,
                "dexforce_core.pipeline:replay_job",
                _replay,
                "Stage-2 replays",
            ),
            JobKind(
                "sweep", SweepParams, "dexforce_core.pipeline:sweep", _sweep, "k_f sensitivity"
            ),
            JobKind(
                "recommend",
                RecommendParams,
                "dexforce_core.pipeline:recommend",
                _recommend,
                "recommended k_f",
            ),
            JobKind(
                "train",
                TrainParams,
                "dexforce_core.learn.runs:train_policy",
                _train,
                "train a policy",
            ),
            JobKind(
                "evaluate",
                EvaluateParams,
                "dexforce_core.learn.runs:evaluate",
                _evaluate,
                "rollouts",
            ),
            JobKind(
                "export",
                ExportParams,
                "dexforce_core.interop.export:export",
                _export,
                "LeRobot / DP zarr dataset",
            ),
            JobKind(
                "import",
                ImportParams,
                "dexforce_core.interop.ros2_import:import_bag",
                _import,
                "ROS 2 bag -> recording",
            ),
        )
    )
