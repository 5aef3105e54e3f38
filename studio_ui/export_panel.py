"""Export: the recordings the Recordings tab's filters show, as a LeRobot or zarr dataset.

The button submits an `export` job (the same as POST /api/jobs) naming exactly the
listed recordings; the dataset lands in `<data_dir>/exports/<name>`. The form's choices
come from the job kind's parameter model, so it offers what the API accepts. Progress
shows as a bar with an ETA; a refusal (mixed tasks, no images, an existing name) or a
failed job shows its message in red where the progress was.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import get_args

import viser

from dexforce_core.errors import DexForceError
from server.job_kinds import ExportParams
from server.jobdb import JobRecord
from server.jobs import JobRunner
from server.store import RecordingInfo
from studio_ui.jobs_view import JobProgress, watch

FPS_CHOICES = ("30", "10")


def choices(field: str) -> tuple[str, ...]:
    """The values ExportParams accepts for a Literal field."""
    return tuple(get_args(ExportParams.model_fields[field].annotation))


class ExportPanel:
    """The export form, its button, the job's progress and where the dataset went."""

    def __init__(
        self,
        server: viser.ViserServer,
        jobs: JobRunner,
        shown: Callable[[], list[RecordingInfo]],
    ) -> None:
        self.jobs, self._shown = jobs, shown
        gui = server.gui
        with gui.add_folder("Export dataset", expand_by_default=False):
            self.format = gui.add_dropdown("Format", choices("format"), initial_value="lerobot")
            self.fps = gui.add_dropdown("Frames per second", FPS_CHOICES, initial_value="30")
            self.action = gui.add_dropdown(
                "Action",
                choices("action"),
                initial_value=ExportParams.model_fields["action"].default,
            )
            self.images = gui.add_checkbox(
                "Wrist images", True, hint="LeRobot video / zarr data/img"
            )
            self.name = gui.add_text("Name", "", hint="folder under exports/; new one when empty")
            self.button = gui.add_button(
                "Export the listed recordings", icon=viser.Icon.DATABASE_EXPORT
            )
            self.progress = JobProgress(server)
            self.result = gui.add_markdown("")
        self.job: JobRecord | None = None

        @self.button.on_click
        def _(_event) -> None:
            self.export()

    def export(self) -> JobRecord | None:
        """Submit an export of the recordings the filters show; None if refused (shown)."""
        self.result.content = ""
        try:
            infos = self._shown()
            if not infos:
                raise DexForceError("no recordings match the filters: nothing to export")
            params = {
                "format": str(self.format.value),
                "recordings": [{"task": i.task, "id": i.id} for i in infos],
                "fps": int(self.fps.value),
                "action": str(self.action.value),
                "images": bool(self.images.value),
                "name": str(self.name.value).strip() or None,
            }
            job = self.jobs.submit("export", params)
        except DexForceError as exc:
            self.progress.fail(str(exc))
            return None
        self.job = job
        self.progress.show(job)
        watch(self.jobs, job.id, self._update, self._done)
        return job

    def _update(self, job: JobRecord) -> None:
        self.job = job
        self.progress.show(job)

    def _done(self, job: JobRecord) -> None:
        if job.state != "succeeded" or not job.result:
            return
        r = job.result
        skipped = r.get("skipped") or []
        note = f"  \n⚠ skipped {len(skipped)} failing their check" if skipped else ""
        self.result.content = (
            f"**{r.get('episodes')}** episodes, {r.get('frames')} frames → `{r.get('out')}` "
            f"({r.get('size_bytes', 0) / 1e6:.1f} MB){note}"
        )
