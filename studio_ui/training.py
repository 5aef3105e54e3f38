"""Train and evaluate: launch `train` / `evaluate` jobs and follow them.

The choices (observation and action variants, model size) come from the job kind's
parameter model, so the form offers exactly what `POST /api/jobs` accepts, and the
numbers are checked by its fields (`CheckedField`). The dataset is the loaded
recording's task (`follow_task`); observations that need wrist images are offered only
when that task's Stage-2 replays carry them (else a line says how to make some). Below
the size, an estimate of the training time for the data at hand
(`dexforce_core.train_estimate`, measured throughput).

Each part of the panel follows one job: a new training replaces the one followed (its
progress, loss curve and Cancel); updates of an older job no longer reach the panel.
The loss curve is read from the job's progress messages ("... loss 0.123 ..."), the
one channel every job kind already reports through. A failed job shows its message
in red where its progress was. "Policy run" offers only runs that hold a checkpoint
(a training cancelled before its first one leaves a folder without); starting an
evaluation clears the previous result. After an evaluation, its outcome counts are
shown and its rollouts can be loaded on the timeline.
"""

from __future__ import annotations

import re
import threading
import uuid
from collections.abc import Callable
from typing import get_args

import numpy as np
import viser
import viser.uplot as up

from dexforce_core.errors import ConfigError, DexForceError
from dexforce_core.policy_runs import trained_runs
from dexforce_core.recording import OUTCOMES
from dexforce_core.tasks import task_names
from dexforce_core.train_estimate import train_seconds
from server.job_kinds import EvaluateParams, TrainParams
from server.jobdb import JobRecord
from server.jobs import JobRunner
from server.paths import POLICIES_DIR
from server.store import RecordingStore
from studio_ui.fields import CheckedField, field_adapter
from studio_ui.jobs_view import JobProgress, format_duration, watch

LOSS_RE = re.compile(r"\bloss\b[\s=:]*([-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)")
NONE = "(none)"


def variants(field: str) -> tuple[str, ...]:
    return tuple(get_args(TrainParams.model_fields[field].annotation))


def parse_loss(message: str) -> float | None:
    """The loss a progress message reports ("epoch 3/100 loss 0.0412"), or None."""
    match = LOSS_RE.search(message or "")
    return float(match.group(1)) if match else None


def outcome_counts(result: dict) -> dict[str, int]:
    """success / partial / failure counts from an evaluation result (either a list of
    labels under "outcomes" or counts under the label names)."""
    labels = result.get("outcomes")
    if isinstance(labels, list):
        return {o: sum(1 for x in labels if x == o) for o in OUTCOMES}
    return {o: int(result.get(o, 0) or 0) for o in OUTCOMES}


def uses_images(observation: str) -> bool:
    return observation.startswith("rgb")


class TrainingPanel:
    """The train / evaluate form, progress, loss curve and results."""

    def __init__(
        self,
        server: viser.ViserServer,
        jobs: JobRunner,
        store: RecordingStore,
        on_load: Callable[[str, str], object],
    ) -> None:
        self.server, self.jobs, self.store, self._on_load = server, jobs, store, on_load
        self._lock = threading.RLock()
        gui = server.gui
        tasks = task_names() or ("none",)
        default = "slide_cube" if "slide_cube" in tasks else tasks[0]
        self.task = gui.add_dropdown("Dataset (Stage-2 of task)", tasks, initial_value=default)
        self.observation = gui.add_dropdown(
            "Observation", variants("observation"), initial_value=_default("observation")
        )
        self.images_hint = gui.add_markdown("", visible=False)
        self.action = gui.add_dropdown(
            "Action", variants("action"), initial_value=_default("action")
        )
        self.goal = gui.add_checkbox(
            "Observe goal",
            bool(TrainParams.model_fields["goal"].default),
            hint="state observations include the task's goal marker, as the wrist image does",
        )
        self.size = gui.add_dropdown("Model size", variants("size"), initial_value=_default("size"))
        self.epochs = CheckedField(server, "Epochs", 100, field_adapter(TrainParams, "epochs"))
        self.estimate = gui.add_markdown("")
        self.train_buttons = gui.add_button_group("Training", ("train", "cancel"))
        self.train_progress = JobProgress(server)
        self._loss_folder = gui.add_folder("Loss", visible=False)
        self.loss_chart: viser.GuiUplotHandle | None = None
        with gui.add_folder("Evaluate"):
            self.run_name = gui.add_dropdown("Policy run", (NONE,), initial_value=NONE)
            self.n_rollouts = CheckedField(
                server, "Rollouts", 30, field_adapter(EvaluateParams, "n")
            )
            self.eval_button = gui.add_button("Evaluate", icon=viser.Icon.CHART_LINE)
            self.eval_progress = JobProgress(server)
            self.eval_result = gui.add_markdown("")
            self.rollouts = gui.add_dropdown("Watch rollout", (NONE,), initial_value=NONE)
        self._job: JobRecord | None = None
        self._eval_job: JobRecord | None = None
        self._loss: list[tuple[float, float]] = []
        self._rollouts: dict[str, tuple[str, str]] = {}
        self._wire()
        self.follow_task(str(self.task.value))
        self.refresh_runs()

    @property
    def job(self) -> JobRecord | None:
        """The training job this panel follows (and Cancel acts on)."""
        return self._job

    # -- the form ----------------------------------------------------------------------

    def follow_task(self, task: str) -> None:
        """Use `task`'s Stage-2 replays: offer what they allow and estimate the time."""
        if task in self.task.options and self.task.value != task:
            self.task.value = task  # type: ignore[misc]
        # Under the lock, so that two calls (a replay ending, a store change) never leave
        # one's options beside the other's hint; the hint first, so whoever sees rgb
        # offered also sees the hint gone.
        with self._lock:
            with_images = any(i.has_images for i in self._replays())
            self.images_hint.content = (
                "rgb observations need Stage-2 replays with wrist images: tick "
                "*with wrist images* in **k_f & Stage 2**."
            )
            self.images_hint.visible = not with_images
            allowed = tuple(v for v in variants("observation") if with_images or not uses_images(v))
            self.observation.options = allowed
            if self.observation.value not in allowed:
                self.observation.value = allowed[0]  # type: ignore[misc]
        self.show_estimate()

    def show_estimate(self) -> None:
        replays = [i for i in self._replays() if i.label == "success"]
        try:
            epochs = int(self.epochs.value())
        except ConfigError:
            self.estimate.content = ""
            return
        if not replays:
            self.estimate.content = f"No successful Stage-2 replays of {self.task.value} yet."
            return
        seconds = train_seconds(
            [i.n_frames for i in replays],
            epochs,
            str(self.size.value),  # type: ignore[arg-type]
            uses_images(str(self.observation.value)),
        )
        self.estimate.content = (
            f"≈ {format_duration(seconds)} for {len(replays)} replay(s) × {epochs} epochs "
            f"({self.size.value}, on a 2-core CPU)"
        )

    def _replays(self) -> list:
        try:
            return self.store.list(str(self.task.value), "replay")
        except DexForceError:
            return []

    # -- train -------------------------------------------------------------------------

    def train(self) -> JobRecord | None:
        run = f"{self.task.value}-{self.observation.value}-{uuid.uuid4().hex[:8]}"
        try:
            params = {
                "task": str(self.task.value),
                "observation": str(self.observation.value),
                "action": str(self.action.value),
                "size": str(self.size.value),
                "epochs": self.epochs.value(),
                "goal": bool(self.goal.value),
                "run": run,
            }
            job = self.jobs.submit("train", params)
        except DexForceError as exc:
            self.train_progress.fail(str(exc))
            return None
        with self._lock:
            self._job, self._loss = job, []
            if self.loss_chart is not None:
                self.loss_chart.remove()
                self.loss_chart = None
            self.train_progress.show(job)
        watch(self.jobs, job.id, self._train_update, self._train_done)
        return job

    def cancel(self) -> None:
        job = self._job
        if job is None or job.done:
            return
        try:
            self.jobs.cancel(job.id)
        except DexForceError as exc:
            self.train_progress.fail(str(exc))

    def _train_update(self, job: JobRecord) -> None:
        with self._lock:
            if self._job is None or job.id != self._job.id:
                return  # an older job: the panel follows the newest
            self._job = job
            self.train_progress.show(job)
            loss = parse_loss(job.message)
            epochs = float(job.params.get("epochs", 1))
            if loss is not None and (not self._loss or self._loss[-1][1] != loss):
                self._loss.append((job.progress * epochs, loss))
                self._show_loss()

    def _train_done(self, job: JobRecord) -> None:
        self.refresh_runs(select=str(job.params.get("run") or ""))

    def _show_loss(self) -> None:
        x = np.array([p[0] for p in self._loss])
        y = np.array([p[1] for p in self._loss])
        if len(x) < 2:
            return
        data = (x, y)
        if self.loss_chart is None:
            self._loss_folder.visible = True
            with self._loss_folder:
                series: tuple[up.Series, ...] = (
                    {"label": "epoch"},
                    {"label": "loss", "stroke": "#2f6fe4", "width": 1.5},
                )
                self.loss_chart = self.server.gui.add_uplot(
                    data, series, scales={"x": {"time": False}}, legend={"show": False},
                    height=140, aspect=2.0,
                )  # fmt: skip
        else:
            self.loss_chart.data = data

    # -- evaluate ----------------------------------------------------------------------

    def refresh_runs(self, select: str | None = None) -> list[str]:
        """Offer the policy runs that hold a checkpoint (newest first)."""
        runs = trained_runs(self.jobs.ctx.data_dir / POLICIES_DIR)
        current = str(self.run_name.value)
        self.run_name.options = tuple(runs) or (NONE,)
        pick = select if select in runs else current if current in runs else None
        self.run_name.value = pick or (runs[0] if runs else NONE)  # type: ignore[misc]
        return runs

    def evaluate(self) -> JobRecord | None:
        with self._lock:  # what is shown belongs to the evaluation about to run, or none
            self.eval_result.content = ""
            self._rollouts = {}
            self.rollouts.options = (NONE,)
        run = str(self.run_name.value)
        try:
            if run == NONE:
                raise ConfigError("no trained policy yet: train one (it is offered here)")
            job = self.jobs.submit("evaluate", {"run": run, "n": self.n_rollouts.value()})
        except DexForceError as exc:
            self.eval_progress.fail(str(exc))
            return None
        self._eval_job = job
        self.eval_progress.show(job)
        watch(self.jobs, job.id, self._eval_update, self._eval_done)
        return job

    def _eval_update(self, job: JobRecord) -> None:
        if self._eval_job is not None and job.id == self._eval_job.id:
            self.eval_progress.show(job)

    def _eval_done(self, job: JobRecord) -> None:
        if self._eval_job is None or job.id != self._eval_job.id:
            return
        if job.state != "succeeded" or not job.result:
            return
        counts = outcome_counts(job.result)
        self.eval_result.content = " · ".join(f"**{o}** {counts[o]}" for o in OUTCOMES)
        made = job.result.get("outputs", {}).get("recordings", [])
        self._rollouts = {f"{r['task']}/{r['id']}": (r["task"], r["id"]) for r in made}
        self.rollouts.options = tuple(self._rollouts) or (NONE,)

    def _wire(self) -> None:
        @self.train_buttons.on_click
        def _(event) -> None:
            (self.train if event.target.value == "train" else self.cancel)()

        @self.eval_button.on_click
        def _(_event) -> None:
            self.evaluate()

        @self.rollouts.on_update
        def _(event) -> None:
            ref = self._rollouts.get(str(event.target.value))
            if event.client_id is not None and ref is not None:
                self._on_load(*ref)

        @self.task.on_update
        def _(event) -> None:
            if event.client_id is not None:
                self.follow_task(str(event.target.value))

        for handle in (self.size, self.observation):
            handle.on_update(lambda _event: self.show_estimate())
        self.epochs.on_valid(lambda _value: self.show_estimate())


def _default(field: str) -> str:
    return str(TrainParams.model_fields[field].default)
