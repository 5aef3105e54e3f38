"""The timeline, a panel floating along the bottom edge of the page.

Slider over the recording's time, transport (frame back, play/pause, frame forward),
speed 0.25x-4x, loop, hotkeys (K play/pause, J/L frame back/forward), a readout and
the uPlot chart of per-finger |f| with the cursor and the contact / event bands
(`studio_ui.plot`); a replay shown beside its demo has both stages' |f| per finger
overlaid and its force fidelity in the readout. In live teaching the slider is disabled
and the chart rolls over the last LIVE_WINDOW_S.

The hotkeys are letters: viser's hotkeys fire wherever the focus is except in text
inputs, so arrow keys or space would also move the timeline while they move a focused
slider (k_f) or press a focused button; the timeline's own slider steps by a frame
with the arrow keys when it has the focus.

User actions go to a `TimelineController` (the studio), which changes its state and
wakes the frame thread; the frame thread calls `show_*` inside its atomic block.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import viser

from dexforce_core.fidelity import figures_text
from studio_ui.plot import ForceChart, chart_axes, chart_scales
from studio_ui.tracks import SPEEDS, Playback

TRANSPORT = ("◀ frame (J)", "▶ play / pause (K)", "frame ▶ (L)")
LIVE_WINDOW_S = 10.0
TIME_DECIMALS = 2
CHART_HEIGHT = 120


class TimelineController(Protocol):
    def request_seek(self, t: float) -> None: ...
    def toggle_play(self) -> None: ...
    def step_frames(self, n: int) -> None: ...
    def set_speed(self, speed: float) -> None: ...
    def set_loop(self, loop: bool) -> None: ...


def speed_label(speed: float) -> str:
    return f"{speed:g}x"


def fidelity_line(report: dict | None) -> str:
    """The readout's fidelity line for a `fidelity_report` (empty without a replay)."""
    if report is None:
        return ""
    if not report.get("available"):
        return f"force fidelity unavailable: {report.get('reason', '')}"
    parts = [f"**{name}** {figures_text(fig)}" for name, fig in report["fingers"].items()]
    return "force fidelity vs demo: " + " · ".join(parts)


class TimelinePanel:
    """The timeline's handles; see the module docstring."""

    def __init__(self, server: viser.ViserServer, controller: TimelineController) -> None:
        self.server = server
        gui = server.gui
        self.panel = gui.add_panel()
        self.tab = self.panel.add_tab("Timeline", viser.Icon.TIMELINE)
        with self.tab:
            self.readout = gui.add_markdown(
                "Nothing loaded: pick a recording or start live teaching."
            )
            self.slider = gui.add_slider("t (s)", 0.0, 1.0, 1.0 / 30.0, 0.0, disabled=True)
            self.transport = gui.add_button_group("Transport", TRANSPORT)
            self.speed = gui.add_button_group("Speed", tuple(speed_label(s) for s in SPEEDS))
            self.loop = gui.add_checkbox("Loop", initial_value=False)
            self._chart_order: float | None = None
            self._fidelity = ""
            self.chart = self._new_chart(
                (np.zeros(2), np.zeros(2)), ({"label": "t (s)"}, {"label": "|f| (N)"}), None,
                chart_scales((0.0, 1.0)), chart_axes(False),
            )  # fmt: skip
        self.panel.float(x=15, y=-15, width=1000, height=300)  # leaves the contact in view
        self.commands = {
            "play": gui.add_command("Play / pause", hotkey="K"),
            "back": gui.add_command("Previous frame", hotkey="J"),
            "forward": gui.add_command("Next frame", hotkey="L"),
        }
        self._wire(controller)

    # -- drawn by the frame thread -----------------------------------------------------

    def show_playback(self, playback: Playback, chart: ForceChart, k_f: float) -> None:
        """Set the slider range and rebuild the chart for a newly loaded playback."""
        self.slider.disabled = False
        self.slider.min, self.slider.max = (
            playback.t_start,
            max(playback.t_end, playback.t_start + 1e-3),
        )
        self.slider.step = playback.frame_dt
        self.slider.precision = TIME_DECIMALS  # shown as 4.97, not 4.966666666666545
        self.slider.value = playback.t  # type: ignore[misc]
        self._fidelity = fidelity_line(playback.fidelity())
        self.chart.remove()
        with self.tab:
            self.chart = self._new_chart(
                chart.data(playback.t, k_f), chart.series, chart.bands, chart.scales, chart.axes
            )
        self.show_readout(playback)

    def show_time(self, playback: Playback) -> None:
        self.slider.value = playback.t  # type: ignore[misc]

    def show_chart(self, chart: ForceChart, t: float, k_f: float) -> None:
        self.chart.data = chart.data(t, k_f)

    def show_readout(self, playback: Playback) -> None:
        p = playback.primary
        i = p.index(playback.t)
        pair = (
            f" · compared with {playback.companion.id} ({playback.companion.stage})"
            if playback.companion
            else ""
        )
        state = "playing" if playback.playing else "paused"
        self.readout.content = (
            f"**{p.name}** · {p.stage} · {p.meta.success or 'unlabelled'}{pair}  \n"
            f"t = {playback.t:6.2f} / {playback.t_end:.2f} s · frame {i + 1}/{len(p.t)} · "
            f"{state} at {speed_label(playback.speed)}"
            + (f"  \n{self._fidelity}" if self._fidelity else "")
        )

    def show_live(self, data, series, bands, scales, sim_time: float, status: str) -> None:
        """Rolling live chart and readout (slider disabled)."""
        self.slider.disabled = True
        if len(series) != len(self.chart.series):
            self.chart.remove()
            with self.tab:
                self.chart = self._new_chart(data, series, bands, scales, chart_axes(False))
        else:
            self.chart.scales = scales
            self.chart.data = data
        self.readout.content = f"**live** · sim t = {sim_time:6.2f} s · {status}"

    # -- internals ---------------------------------------------------------------------

    def _new_chart(self, data, series, bands, scales, axes) -> viser.GuiUplotHandle:
        chart = self.server.gui.add_uplot(
            data, series, bands=bands, scales=scales, axes=axes, legend={"show": False},
            height=CHART_HEIGHT, aspect=4.0, order=self._chart_order,
        )  # fmt: skip
        self._chart_order = chart.order  # a rebuilt chart keeps the first one's place
        return chart

    def _wire(self, c: TimelineController) -> None:
        @self.slider.on_update
        async def _(event) -> None:
            if event.client_id is not None:  # a user's scrub; ours come back with None
                c.request_seek(float(event.target.value))

        @self.transport.on_click
        def _(event) -> None:
            if event.target.value == TRANSPORT[1]:
                c.toggle_play()
            else:
                c.step_frames(-1 if event.target.value == TRANSPORT[0] else 1)

        @self.speed.on_click
        def _(event) -> None:
            c.set_speed(float(event.target.value.rstrip("x")))

        @self.loop.on_update
        def _(event) -> None:
            c.set_loop(bool(event.target.value))

        self.commands["play"].on_trigger(lambda _: c.toggle_play())
        self.commands["back"].on_trigger(lambda _: c.step_frames(-1))
        self.commands["forward"].on_trigger(lambda _: c.step_frames(1))
