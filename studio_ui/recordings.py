"""The recordings panel: filter the store by task, stage and label; pick one to load it.

Lists come from `RecordingStore.list` (the same service as GET /api/recordings).
Picking an entry in "Recording" loads it (a Stage-2 replay loads with its source), and
so does "Load": a dropdown sends nothing when the entry chosen is the one already shown
(the only recording, or the one the studio selected), so the button is the way to load
that one. `shown()` is what the current filter lists, for actions on the whole list.
"""

from __future__ import annotations

from collections.abc import Callable

import viser

from dexforce_core.errors import DexForceError
from dexforce_core.recording import STAGES
from dexforce_core.tasks import task_names
from server.store import LABELS, RecordingInfo, RecordingStore

ALL = "all"
NONE = "(none)"


def entry_label(info: RecordingInfo) -> str:
    return f"{info.task}/{info.id} · {info.meta.stage} · {info.label} · {info.duration:.2f} s"


class RecordingsPanel:
    """Filters, the recording picker and a count, in the current GUI container."""

    def __init__(
        self,
        server: viser.ViserServer,
        store: RecordingStore,
        on_load: Callable[[str, str], object],
        on_error: Callable[[str], None],
    ) -> None:
        self.store, self._on_load, self._on_error = store, on_load, on_error
        gui = server.gui
        self.task = gui.add_dropdown("Task", (ALL, *task_names()), initial_value=ALL)
        self.stage = gui.add_dropdown("Stage", (ALL, *STAGES), initial_value=ALL)
        self.label = gui.add_dropdown("Label", (ALL, *LABELS), initial_value=ALL)
        self.pick = gui.add_dropdown("Recording", (NONE,), initial_value=NONE)
        self.load_button = gui.add_button("Load", icon=viser.Icon.PLAYER_PLAY)
        self.refresh_button = gui.add_button("Refresh", icon=viser.Icon.REPEAT)
        self.summary = gui.add_markdown("")
        self._by_label: dict[str, tuple[str, str]] = {}
        self._shown: list[RecordingInfo] = []
        self._wire()

    def shown(self) -> list[RecordingInfo]:
        """The recordings the current filters list (as of the last refresh)."""
        return list(self._shown)

    def refresh(self, select: tuple[str, str] | None = None) -> list[RecordingInfo]:
        """Re-list with the current filters; `select` marks that recording as picked."""
        pick = lambda v: None if v == ALL else str(v)  # noqa: E731
        try:
            infos = self.store.list(
                pick(self.task.value), pick(self.stage.value), pick(self.label.value)
            )
        except DexForceError as exc:
            self.summary.content = f"⚠ {exc}"
            self._shown = []
            return []
        self._shown = infos
        self._by_label = {entry_label(i): (i.task, i.id) for i in infos}
        options = tuple(self._by_label) or (NONE,)
        chosen = next((k for k, v in self._by_label.items() if v == select), None)
        current = chosen or (self.pick.value if self.pick.value in self._by_label else options[0])
        self.pick.options = options
        self.pick.value = current  # type: ignore[misc]
        self.summary.content = f"{len(infos)} recording(s) match."
        return infos

    def _wire(self) -> None:
        def refresh(_event) -> None:
            self.refresh()

        for dropdown in (self.task, self.stage, self.label):
            dropdown.on_update(refresh)
        self.refresh_button.on_click(refresh)

        @self.pick.on_update
        def _(event) -> None:
            if event.client_id is not None:  # picked by a user, not set by refresh
                self.load_picked()

        self.load_button.on_click(lambda _event: self.load_picked())

    def load_picked(self) -> None:
        """Load the recording the picker shows (nothing when it shows none)."""
        ref = self._by_label.get(str(self.pick.value))
        if ref is None:
            return
        try:
            self._on_load(*ref)
        except DexForceError as exc:
            self._on_error(str(exc))
