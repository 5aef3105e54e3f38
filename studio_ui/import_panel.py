"""The Import control (Recordings tab): a real-robot ROS 2 bag in, as a recording.

Pick a preset and/or upload a map (JSON), the sim task the demo shows (or none: a
hand-only demo that cannot be replayed in simulation) and the stage, then upload the
bag (.mcap). The bag is staged and handed to the `import` job exactly as
POST /api/recordings/import does (`server.imports`); the job's progress is shown, and
the recording is loaded when it is made, with the import's warnings (a /tf
disagreement, skipped fingers, an early end) in the status line.

viser hands an upload over in memory, so bags of hundreds of MB are better imported
with `dexforce import` or the REST route, which stream.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import viser

from dexforce_core.errors import DexForceError
from dexforce_core.interop.ros2_map import load_map, map_from_json
from dexforce_core.kinds import IMPORT_STAGES, ROS2_PRESETS
from dexforce_core.tasks import task_names
from server.imports import staged_import
from server.jobdb import JobRecord
from server.jobs import JobRunner
from server.store import RecordingStore
from studio_ui.jobs_view import JobProgress

log = logging.getLogger(__name__)

NO_PRESET = "(map file only)"
NO_TASK = "(none: hand only)"


class ImportPanel:
    """The import folder, in the current GUI container."""

    def __init__(
        self,
        server: viser.ViserServer,
        store: RecordingStore,
        jobs: JobRunner,
        on_imported: Callable[[str, str], object],
    ) -> None:
        self.store, self.jobs, self._on_imported = store, jobs, on_imported
        self.map: dict | None = None
        gui = server.gui
        with gui.add_folder("Import ROS 2 bag", expand_by_default=False):
            self.preset = gui.add_dropdown(
                "Preset", (*ROS2_PRESETS, NO_PRESET), initial_value=ROS2_PRESETS[0]
            )
            self.map_button = gui.add_upload_button("Map (JSON)", icon=viser.Icon.FILE_UPLOAD)
            self.map_status = gui.add_markdown("No map file: the preset as it is.")
            self.task = gui.add_dropdown(
                "Sim task", (NO_TASK, *task_names()), initial_value=NO_TASK
            )
            self.stage = gui.add_dropdown("Stage", IMPORT_STAGES, initial_value=IMPORT_STAGES[0])
            self.bag_button = gui.add_upload_button("Import bag (.mcap)", icon=viser.Icon.UPLOAD)
            self.progress = JobProgress(server)
        self._wire()

    def _wire(self) -> None:
        @self.map_button.on_upload
        def _(event) -> None:
            upload = event.target.value
            self.set_map(upload.name, upload.content)

        @self.bag_button.on_upload
        def _(event) -> None:
            upload = event.target.value
            self.submit(upload.name, upload.content)

    @property
    def preset_name(self) -> str | None:
        value = str(self.preset.value)
        return None if value == NO_PRESET else value

    def set_map(self, name: str, content: bytes) -> dict | None:
        """Read an uploaded map and check it against the chosen preset; say what is wrong."""
        try:
            rmap = map_from_json(content)
            load_map(rmap, rmap.get("preset", self.preset_name))
        except DexForceError as exc:
            self.map = None
            self.map_status.content = f"⚠ {name}: {exc}"
            return None
        self.map = rmap
        self.map_status.content = f"Map **{name}** ({len(rmap.get('fingers', {}))} finger(s))."
        return rmap

    def submit(self, filename: str, content: bytes) -> JobRecord | None:
        """Stage `content` and queue its import job; None (and the reason) if refused."""
        task = None if self.task.value == NO_TASK else str(self.task.value)
        preset = None if self.map and "preset" in self.map else self.preset_name

        def stage_and_submit() -> JobRecord:
            with staged_import(self.store.data_dir) as staged:
                staged.file.write(content)
                return staged.submit(
                    self.jobs, filename, map=self.map, preset=preset, task=task,
                    stage=str(self.stage.value),
                )  # fmt: skip

        return self.progress.follow(self.jobs, stage_and_submit, self._done)

    def _done(self, job: JobRecord) -> None:
        if job.state != "succeeded" or not job.result:
            return  # the status line shows the job's message
        result = job.result
        notes = [*result.get("warnings", []), *([result["ended"]] if result.get("ended") else [])]
        tf = ", ".join(
            f"{f} {c['max_mm']:.1f} mm" for f, c in result.get("tf_check", {}).items() if c.get("n")
        )
        self.progress.status.content = (
            f"**Imported** {result.get('frames', 0)} frames ({result.get('duration_s', 0):.1f} s)"
            + (f" · /tf vs FK: {tf}" if tf else "")
            + "".join(f"  \n⚠ {n}" for n in notes)
        )
        made = result.get("outputs", {}).get("recordings", [])
        if made:
            self._on_imported(made[0]["task"], made[0]["id"])
