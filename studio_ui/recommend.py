"""The k_f recommendation, in the k_f tab: run a `recommend` job, show it, set k_f to it.

Task and variant (following the recording loaded on the timeline), the number of demos
and the k_f step; "Recommend k_f" submits a `recommend` job, which the task's cache
serves at once while its demos are unchanged. The result shows the ranges'
intersection and centre, the force-error minimum inside it (the recommendation) and
the fidelity at 0.0045 and there; "Set k_f" moves the k_f inputs to the
recommendation. Choosing a task shows its latest cached recommendation, if any.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import viser

from dexforce_core.constants import K_F_DEFAULT, RECOMMEND_K_F_STEP
from dexforce_core.errors import DexForceError
from dexforce_core.fidelity import figures_text
from dexforce_core.pipeline.recommend_cache import latest
from dexforce_core.tasks import get_task, task_names
from server.jobdb import JobRecord
from server.jobs import JobRunner
from studio_ui.jobs_view import JobProgress


class RecommendPanel:
    """The recommendation form, its progress, result and set button (current container)."""

    def __init__(
        self,
        server: viser.ViserServer,
        jobs: JobRunner,
        data_dir: Path,
        set_k_f: Callable[[float], None],
    ) -> None:
        self.jobs, self.data_dir, self._set_k_f = jobs, Path(data_dir), set_k_f
        gui = server.gui
        tasks = task_names() or ("none",)
        self.task = gui.add_dropdown("Task", tasks, initial_value=tasks[0])
        self.variant = gui.add_dropdown("Variant", _variants(tasks[0]), initial_value="default")
        self.n = gui.add_number("Demos", 10, min=1, max=1000, step=1)
        self.step = gui.add_number(
            "k_f step (m/N)", RECOMMEND_K_F_STEP, min=0.0001, max=0.005, step=0.0001
        )
        self.button = gui.add_button("Recommend k_f", icon=viser.Icon.WAND)
        self.progress = JobProgress(server)
        self.result = gui.add_markdown("")
        self.set_button = gui.add_button("Set k_f", icon=viser.Icon.CHECK, disabled=True)
        self.recommended: float | None = None
        self._wire()
        self.show_cached()

    def _wire(self) -> None:
        @self.task.on_update
        def _(event) -> None:
            if event.client_id is not None:
                self.variant.options = _variants(str(self.task.value))
                self.variant.value = "default"  # type: ignore[misc]
                self.show_cached()

        @self.variant.on_update
        def _(event) -> None:
            if event.client_id is not None:
                self.show_cached()

        @self.button.on_click
        def _(_event) -> None:
            self.run()

        @self.set_button.on_click
        def _(_event) -> None:
            if self.recommended is not None:
                self._set_k_f(self.recommended)

    def show_task(self, task: str, variant: str = "default") -> None:
        """Follow a recording of `task` (`variant`) and show its cached recommendation."""
        if task not in self.task.options:
            return
        self.task.value = task  # type: ignore[misc]
        self.variant.options = _variants(task)
        self.variant.value = variant if variant in self.variant.options else "default"  # type: ignore[misc]
        self.show_cached()

    def show_cached(self) -> None:
        cached = latest(self.data_dir, str(self.task.value), str(self.variant.value))
        if cached is None:
            self.recommended = None
            self.set_button.disabled = True
            self.result.content = "No recommendation for this task yet."
        else:
            self.show(cached, note="cached")

    def run(self) -> JobRecord | None:
        params = {
            "task": str(self.task.value),
            "variant": str(self.variant.value),
            "n": int(self.n.value),
            "step": float(self.step.value),
        }
        return self.progress.follow(
            self.jobs, lambda: self.jobs.submit("recommend", params), self._done
        )

    def _done(self, job: JobRecord) -> None:
        if job.state == "succeeded" and job.result:
            self.show(job.result, note="from the cache" if job.result.get("cached") else "new")

    def show(self, result: dict, note: str = "") -> None:
        """Show a `recommend` result and arm the set button with its recommendation."""
        self.recommended = result.get("recommended")
        self.set_button.disabled = self.recommended is None
        self.set_button.label = (
            "Set k_f" if self.recommended is None else f"Set k_f = {self.recommended:g}"
        )
        self.result.content = recommendation_text(result) + (f"  \n_{note}_" if note else "")


def recommendation_text(r: dict) -> str:
    """Markdown: the recommendation, the ranges' intersection and the fidelity."""
    head = f"{r['n_demos']} demos of {r['task']} ({r['variant']}), step {r['step']:g} m/N"
    if r.get("intersection") is None:
        return f"**No permissible k_f**: every demo's replay fails at {K_F_DEFAULT}  \n{head}"
    lo, hi = r["intersection"]
    best = r.get("recommended")
    lines = [
        "**No force error could be measured**"
        if best is None
        else f"**Recommended k_f = {best:g} m/N** (least median force error in range)",
        f"ranges' intersection [{lo:g}, {hi:g}] m/N, centre {r['centre']:g}  \n{head}",
    ]
    for where, key in ((best, "fidelity_at_recommended"), (K_F_DEFAULT, "fidelity_at_default")):
        fig = r.get(key)
        if fig:
            lines.append(f"at {where:g}: {figures_text(fig)}")
    if r.get("excluded"):
        lines.append(f"fail at {K_F_DEFAULT} (left out): {len(r['excluded'])} demo(s)")
    return "  \n".join(lines)


def _variants(task: str) -> tuple[str, ...]:
    try:
        return tuple(get_task(task).info.variants)
    except DexForceError:
        return ("default",)
