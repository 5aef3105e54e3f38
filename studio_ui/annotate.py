"""Annotate the loaded recording: outcome label, notes, trim range; saved into the file.

The trim range is set from the timeline ("start here" / "end here" take the current
time) or typed. "Save into recording" calls `RecordingStore.annotate`, which rewrites
the MCAP atomically (labels in the metadata and as /events), then the studio reloads
the recording so the timeline shows the new trim band.
"""

from __future__ import annotations

from typing import Protocol

import viser

from dexforce_core.errors import DexForceError
from dexforce_core.recording import OUTCOMES
from server.store import RecordingStore
from studio_ui.tracks import Track

UNLABELLED = "unlabelled"


class AnnotateController(Protocol):
    def current_time(self) -> float | None: ...
    def primary_track(self) -> Track | None: ...
    def reload(self) -> None: ...


class AnnotatePanel:
    """The annotation form, in the current GUI container."""

    def __init__(self, server: viser.ViserServer, store: RecordingStore, c: AnnotateController):
        self.store, self.c = store, c
        gui = server.gui
        self.target = gui.add_markdown("Load a recording to annotate it.")
        self.label = gui.add_dropdown("Outcome", (UNLABELLED, *OUTCOMES), initial_value=UNLABELLED)
        self.notes = gui.add_text("Notes", "")
        self.trim_start = gui.add_number("Trim start (s)", 0.0, min=0.0, step=1.0 / 30.0)
        self.trim_end = gui.add_number("Trim end (s)", 0.0, min=0.0, step=1.0 / 30.0)
        self.trim_buttons = gui.add_button_group("Trim from timeline", ("start here", "end here"))
        self.save_button = gui.add_button("Save into recording", icon=viser.Icon.PENCIL)
        self.status = gui.add_markdown("")
        self._wire()

    def show_track(self, track: Track | None) -> None:
        """Fill the form from a newly loaded recording."""
        if track is None:
            self.target.content = "Load a recording to annotate it."
            return
        meta = track.meta
        self.target.content = f"Annotating **{track.name}**"
        self.label.value = meta.success or UNLABELLED  # type: ignore[misc]
        self.notes.value = str(meta.extra.get("notes", ""))  # type: ignore[misc]
        trim = track.reader.trim or (float(track.t[0]), float(track.t[-1]))
        self.trim_start.value, self.trim_end.value = trim  # type: ignore[misc]
        self.status.content = ""

    def save(self) -> None:
        track = self.c.primary_track()
        if track is None:
            self.status.content = "⚠ Nothing loaded."
            return
        label = str(self.label.value)
        success = next((o for o in OUTCOMES if o == label), None)  # None: unlabelled
        trim = (float(self.trim_start.value), float(self.trim_end.value))
        try:
            self.store.annotate(
                track.task,
                track.id,
                success=success,
                notes=str(self.notes.value),
                trim=trim,
            )
        except DexForceError as exc:
            self.status.content = f"⚠ {exc}"
            return
        self.c.reload()
        self.status.content = f"Saved: {label}, trim {trim[0]:.2f}-{trim[1]:.2f} s."

    def _wire(self) -> None:
        self.save_button.on_click(lambda _: self.save())

        @self.trim_buttons.on_click
        def _(event) -> None:
            t = self.c.current_time()
            if t is None:
                return
            if event.target.value == "start here":
                self.trim_start.value = round(t, 4)  # type: ignore[misc]
            else:
                self.trim_end.value = round(t, 4)  # type: ignore[misc]
