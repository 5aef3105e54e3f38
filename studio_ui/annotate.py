"""Annotate the loaded recording: outcome label, notes, trim range; saved into the file.

The trim range is set from the timeline ("start here" / "end here" take the current
time) or typed, in s to 2 decimals (a recording's own span is shown widened to whole
hundredths, so saving it untouched keeps every frame). The form is checked with the
REST request model (`AnnotateIn`) before anything is written, and saves what it
shows. "Save into recording" calls `RecordingStore.annotate`, which rewrites
the MCAP atomically (labels in the metadata and as /events), then the studio reloads
the recording so the timeline shows the new trim band.
"""

from __future__ import annotations

import math
from typing import Protocol

import viser
from pydantic import TypeAdapter, ValidationError

from dexforce_core.errors import ConfigError, DexForceError
from dexforce_core.recording import OUTCOMES
from server.schemas import AnnotateIn, Seconds
from server.store import RecordingStore
from studio_ui.fields import CheckedField, show_seconds, validation_message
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
        seconds = TypeAdapter(Seconds)
        self.trim_start = CheckedField(server, "Trim start (s)", 0.0, seconds, fmt=show_seconds)
        self.trim_end = CheckedField(server, "Trim end (s)", 0.0, seconds, fmt=show_seconds)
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
        t0, t1 = track.reader.trim or (float(track.t[0]), float(track.t[-1]))
        self.trim_start.set(math.floor(t0 * 100 + 1e-6) / 100)  # widened: keeps every frame
        self.trim_end.set(math.ceil(t1 * 100 - 1e-6) / 100)
        self.status.content = ""

    def save(self) -> None:
        track = self.c.primary_track()
        if track is None:
            self.status.content = "⚠ Nothing loaded."
            return
        label = str(self.label.value)
        success = next((o for o in OUTCOMES if o == label), None)  # None: unlabelled
        try:
            trim = (self.trim_start.value(), self.trim_end.value())
            form = _checked(success, str(self.notes.value), trim)
            self.store.annotate(
                track.task, track.id, success=form.success, notes=form.notes, trim=form.trim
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
            field = self.trim_start if event.target.value == "start here" else self.trim_end
            field.set(round(t, 2))


def _checked(success: str | None, notes: str, trim: tuple[float, float]) -> AnnotateIn:
    """The form as the REST request model (PUT .../annotations); ConfigError with reasons."""
    try:
        return AnnotateIn.model_validate({"success": success, "notes": notes, "trim": trim})
    except ValidationError as exc:
        raise ConfigError(validation_message(exc)) from None
