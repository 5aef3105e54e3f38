"""k_f and Stage 2: the k_f slider + number, "Run Stage 2" and "Sweep k_f".

- k_f (m/N): a slider over the useful range and a number input over the allowed one,
  kept equal; every change goes to the studio, which redraws the targets and the plot.
- "Run Stage 2" submits a `replay` job of the loaded Stage-1 demo with the current
  k_f; when it succeeds the outcome is shown and the replay is loaded together with
  its source, so both play on one timeline.
- "Sweep k_f" submits a `sweep` job and plots each trial's outcome and force error
  (`dexforce_core.fidelity.force_error`) against k_f with the permissible range it found.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import viser
import viser.uplot as up

from dexforce_core.control import K_F_DEFAULT, K_F_RANGE
from dexforce_core.errors import DexForceError
from dexforce_core.fidelity import force_error
from server.jobdb import JobRecord
from server.jobs import JobRunner
from studio_ui.jobs_view import JobProgress, watch
from studio_ui.tracks import Track

SLIDER_MAX = 0.02
K_F_STEP = 0.0001
SCORE = {"success": 1.0, "partial": 0.5, "failure": 0.0}


class TuningController(Protocol):
    def set_k_f(self, k_f: float) -> None: ...
    def stage1_track(self) -> Track | None: ...
    def load_recording(self, task: str, rec_id: str) -> object: ...
    def notify(self, title: str, body: str, error: bool = False) -> None: ...


class TuningPanel:
    """The k_f, replay and sweep controls, in the current GUI container."""

    def __init__(self, server: viser.ViserServer, jobs: JobRunner, c: TuningController) -> None:
        self.server, self.jobs, self.c = server, jobs, c
        gui = server.gui
        gui.add_markdown("Force-informed targets **x_f = x_o + k_f f**.")
        self.k_f_slider = gui.add_slider("k_f (m/N)", 0.0, SLIDER_MAX, K_F_STEP, K_F_DEFAULT)
        self.k_f_number = gui.add_number(
            "k_f exact", K_F_DEFAULT, min=K_F_RANGE[0], max=K_F_RANGE[1], step=K_F_STEP
        )
        with gui.add_folder("Stage 2 replay"):
            self.replay_button = gui.add_button("Run Stage 2", icon=viser.Icon.PLAYER_PLAY)
            self.replay_progress = JobProgress(server)
        with gui.add_folder("k_f sensitivity"):
            self.sweep_button = gui.add_button("Sweep k_f", icon=viser.Icon.ADJUSTMENTS_HORIZONTAL)
            self.sweep_progress = JobProgress(server)
            self.sweep_result = gui.add_markdown("")
            self.sweep_chart: viser.GuiUplotHandle | None = None
            self._sweep_folder = gui.add_folder("Sweep plot", visible=False)
        self._wire()

    @property
    def k_f(self) -> float:
        return float(self.k_f_number.value)

    def _wire(self) -> None:
        @self.k_f_slider.on_update
        def _(event) -> None:
            if event.client_id is not None:
                self._set_k_f(float(event.target.value))

        @self.k_f_number.on_update
        def _(event) -> None:
            if event.client_id is not None:
                self._set_k_f(float(event.target.value))

        @self.replay_button.on_click
        def _(_event) -> None:
            self.run_stage2()

        @self.sweep_button.on_click
        def _(_event) -> None:
            self.run_sweep()

    def set_k_f(self, k_f: float) -> None:
        """Set k_f (m/N) as a user would: both inputs, the targets and the chart follow."""
        self._set_k_f(k_f)

    def _set_k_f(self, k_f: float) -> None:
        k_f = float(np.clip(k_f, *K_F_RANGE))
        self.k_f_number.value = k_f  # type: ignore[misc]
        self.k_f_slider.value = min(k_f, SLIDER_MAX)  # type: ignore[misc]
        self.c.set_k_f(k_f)

    # -- replay ------------------------------------------------------------------------

    def run_stage2(self) -> JobRecord | None:
        """Submit the replay job for the loaded demo; None (and a message) if there is none."""
        demo = self.c.stage1_track()
        if demo is None:
            self.replay_progress.fail("Load a Stage-1 (kinesthetic) recording to replay it.")
            return None
        params = {"recording": {"task": demo.task, "id": demo.id}, "k_f": self.k_f}
        try:
            job = self.jobs.submit("replay", params)
        except DexForceError as exc:
            self.replay_progress.fail(str(exc))
            return None
        self.replay_progress.show(job)
        watch(self.jobs, job.id, self.replay_progress.show, self._replay_done)
        return job

    def _replay_done(self, job: JobRecord) -> None:
        if job.state != "succeeded" or not job.result:
            self.c.notify("Stage 2 did not run", job.message or job.state, error=True)
            return
        result = job.result
        self.replay_progress.status.content = (
            f"**Stage 2: {result.get('outcome', '?')}** at k_f = {result.get('k_f', 0):g} m/N  \n"
            f"{result.get('reason', '')}"
        )
        made = result.get("outputs", {}).get("recordings", [])
        if made:
            self.c.load_recording(made[0]["task"], made[0]["id"])

    # -- sweep -------------------------------------------------------------------------

    def run_sweep(self) -> JobRecord | None:
        demo = self.c.stage1_track()
        if demo is None:
            self.sweep_progress.fail("Load a Stage-1 (kinesthetic) recording to sweep k_f on it.")
            return None
        try:
            job = self.jobs.submit("sweep", {"recording": {"task": demo.task, "id": demo.id}})
        except DexForceError as exc:
            self.sweep_progress.fail(str(exc))
            return None
        self.sweep_progress.show(job)
        watch(self.jobs, job.id, self.sweep_progress.show, self._sweep_done)
        return job

    def _sweep_done(self, job: JobRecord) -> None:
        if job.state != "succeeded" or not job.result:
            self.c.notify("k_f sweep did not finish", job.message or job.state, error=True)
            return
        self.show_sweep(job.result)

    def show_sweep(self, result: dict) -> None:
        """Plot a sweep result: outcome score per k_f and the permissible range."""
        k_min, k_max = result.get("k_min"), result.get("k_max")
        if k_max is None:
            self.sweep_result.content = "**No permissible k_f**: the default 0.0045 already fails."
        else:
            self.sweep_result.content = f"**Permissible k_f: [{k_min:g}, {k_max:g}] m/N**"
        trials = sorted(result.get("trials", []), key=lambda r: r[0])
        if not trials:
            return
        x = np.array([float(r[0]) for r in trials])
        score = np.array([SCORE.get(r[1], 0.0) for r in trials])
        inside = ((x >= (k_min or 0)) & (x <= (k_max if k_max is not None else -1))).astype(float)
        error = np.array([_error(r) for r in trials])  # NaN: no fidelity (uPlot skips it)
        if np.isfinite(error).any():
            i = int(np.nanargmin(error))
            self.sweep_result.content += f"  \nleast force error {error[i]:.0%} at k_f = {x[i]:g}"
        data = (x, score, np.zeros(len(x)), inside, error)
        series: tuple[up.Series, ...] = (
            {"label": "k_f (m/N)"},
            {"label": "outcome (1 success, 0.5 partial, 0 failure)", "stroke": "#2f6fe4",
             "width": 1.5, "points": {"show": True, "size": 5}},
            {"label": "range lo", "stroke": "transparent", "width": 0},
            {"label": "permissible", "stroke": "transparent", "width": 0},
            {"label": "force error (RMS |f_replay - f_demo| / RMS |f_demo|)", "scale": "err",
             "stroke": "#dc2626", "width": 1.5, "points": {"show": True, "size": 4}},
        )  # fmt: skip
        axes: tuple[up.Axis, ...] = (
            {}, {"scale": "y", "label": "outcome"},
            {"scale": "err", "side": 1, "label": "force error", "grid": {"show": False}},
        )  # fmt: skip
        bands: tuple[up.Band, ...] = ({"series": (3, 2), "fill": "rgba(40,185,95,0.25)"},)
        if self.sweep_chart is not None:
            self.sweep_chart.remove()
        self._sweep_folder.visible = True
        with self._sweep_folder:
            self.sweep_chart = self.server.gui.add_uplot(
                data, series, bands=bands, legend={"show": False}, height=150, aspect=2.0,
                scales={"x": {"time": False}, "y": {"auto": False, "range": (-0.05, 1.05)},
                        "err": {"auto": True}}, axes=axes,
            )  # fmt: skip


def _error(trial: list) -> float:
    """A sweep trial's force error ([k_f, label, reason, fidelity]), NaN without one."""
    e = force_error(trial[3]) if len(trial) > 3 else None
    return np.nan if e is None else float(e)
