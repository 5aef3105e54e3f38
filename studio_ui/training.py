"""Train and evaluate: launch `train` / `evaluate` jobs and follow them.

The choices (observation and action variants) come from the job kind's parameter
model, so the form offers exactly what `POST /api/jobs` accepts. A run gets a fresh
name so the follow-up evaluation can name it. Progress shows as a bar with an ETA; the
loss curve is read from the job's progress messages ("... loss 0.123 ..."), the one
channel every job kind already reports through. A failed job -- including a kind this
installation cannot run yet -- shows its message in red where its progress was.
After an evaluation, its outcome counts are shown and its rollouts can be loaded on
the timeline.
"""

from __future__ import annotations

import re
import uuid
from collections.abc import Callable
from typing import get_args

import numpy as np
import viser
import viser.uplot as up

from dexforce_core.errors import DexForceError
from dexforce_core.recording import OUTCOMES
from dexforce_core.tasks import task_names
from server.job_kinds import EvaluateParams, TrainParams
from server.jobdb import JobRecord
from server.jobs import JobRunner
from studio_ui.fields import CheckedField, field_adapter
from studio_ui.jobs_view import JobProgress, watch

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


class TrainingPanel:
    """The train / evaluate form, progress, loss curve and results."""

    def __init__(
        self,
        server: viser.ViserServer,
        jobs: JobRunner,
        on_load: Callable[[str, str], object],
    ) -> None:
        self.server, self.jobs, self._on_load = server, jobs, on_load
        gui = server.gui
        tasks = task_names() or ("none",)
        self.task = gui.add_dropdown("Dataset (Stage-2 of task)", tasks, initial_value=tasks[0])
        defaults = {k: TrainParams.model_fields[k].default for k in ("observation", "action")}
        self.observation = gui.add_dropdown(
            "Observation", variants("observation"), initial_value=defaults["observation"]
        )
        self.action = gui.add_dropdown(
            "Action", variants("action"), initial_value=defaults["action"]
        )
        self.goal = gui.add_checkbox(
            "Observe goal",
            bool(TrainParams.model_fields["goal"].default),
            hint="state observations include the task's goal marker, as the wrist image does",
        )
        self.epochs = CheckedField(server, "Epochs", 100, field_adapter(TrainParams, "epochs"))
        self.train_buttons = gui.add_button_group("Training", ("train", "cancel"))
        self.train_progress = JobProgress(server)
        self._loss_folder = gui.add_folder("Loss", visible=False)
        self.loss_chart: viser.GuiUplotHandle | None = None
        with gui.add_folder("Evaluate"):
            self.run_name = gui.add_text("Policy run", "")
            self.n_rollouts = CheckedField(
                server, "Rollouts", 30, field_adapter(EvaluateParams, "n")
            )
            self.eval_button = gui.add_button("Evaluate", icon=viser.Icon.CHART_LINE)
            self.eval_progress = JobProgress(server)
            self.eval_result = gui.add_markdown("")
            self.rollouts = gui.add_dropdown("Watch rollout", (NONE,), initial_value=NONE)
        self._job: JobRecord | None = None
        self._loss: list[tuple[float, float]] = []
        self._rollouts: dict[str, tuple[str, str]] = {}
        self._wire()

    # -- train -------------------------------------------------------------------------

    def train(self) -> JobRecord | None:
        run = f"{self.task.value}-{self.observation.value}-{uuid.uuid4().hex[:8]}"
        try:
            params = {
                "task": str(self.task.value),
                "observation": str(self.observation.value),
                "action": str(self.action.value),
                "epochs": self.epochs.value(),
                "goal": bool(self.goal.value),
                "run": run,
            }
            job = self.jobs.submit("train", params)
        except DexForceError as exc:
            self.train_progress.fail(str(exc))
            return None
        self._job, self._loss = job, []
        self.run_name.value = run  # type: ignore[misc]
        self.train_progress.show(job)
        watch(self.jobs, job.id, self._train_update)
        return job

    def cancel(self) -> None:
        if self._job is None or self._job.done:
            return
        try:
            self.jobs.cancel(self._job.id)
        except DexForceError as exc:
            self.train_progress.fail(str(exc))

    def _train_update(self, job: JobRecord) -> None:
        self._job = job
        self.train_progress.show(job)
        loss = parse_loss(job.message)
        epochs = float(job.params.get("epochs", 1))
        if loss is not None and (not self._loss or self._loss[-1][1] != loss):
            self._loss.append((job.progress * epochs, loss))
            self._show_loss()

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

    def evaluate(self) -> JobRecord | None:
        try:
            params = {"run": str(self.run_name.value), "n": self.n_rollouts.value()}
            job = self.jobs.submit("evaluate", params)
        except DexForceError as exc:
            self.eval_progress.fail(str(exc))
            return None
        self.eval_progress.show(job)
        watch(self.jobs, job.id, self.eval_progress.show, self._eval_done)
        return job

    def _eval_done(self, job: JobRecord) -> None:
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
