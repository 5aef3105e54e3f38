"""k_f and Stage 2: the k_f slider + number, "Run Stage 2", "Replay all" and "Sweep k_f".

- k_f (m/N): a slider and an exact field over the allowed range, kept equal; the
  field is checked by the replay job's own k_f validator (a bad value is shown with
  its message and changes nothing); every valid change goes to the studio, which
  redraws the targets and the plot. Stage 2 and the sweep use the value shown.
- "Run Stage 2" submits a `replay` job of the loaded Stage-1 demo with the current
  k_f; when it succeeds the outcome is shown and the replay is loaded together with
  its source, so both play on one timeline.
- "Replay all" submits one `replay` job of every successful Stage-1 demo of the loaded
  demo's task at the current k_f (replayed in parallel) and shows the outcome counts.
- "with wrist images" makes Stage 2 record the wrist camera (what rgb policies need);
  `images` is the choice, for any replay started from this tab.
- "Sweep k_f" submits a `sweep` job (at the step shown: the paper's 0.0001 m/N, or
  coarser for a quick look) and plots each trial's outcome against k_f -- the y axis
  reads success / partial / failure -- with the permissible range it found shaded,
  each trial's force error (`dexforce_core.fidelity.force_error`) on a second y axis
  of the same k_f axis, and a vertical marker at the current k_f, which follows the
  slider.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import viser
import viser.uplot as up

from dexforce_core.control import K_F_DEFAULT, K_F_RANGE
from dexforce_core.errors import DexForceError
from dexforce_core.fidelity import force_error
from server.job_kinds import ReplayParams, SweepParams
from server.jobdb import JobRecord
from server.jobs import JobRunner
from studio_ui.fields import CheckedField, field_adapter
from studio_ui.jobs_view import JobProgress
from studio_ui.plot import CURSOR_COLOR, with_cursor
from studio_ui.tracks import Track

K_F_STEP = 0.0001
SCORE = {"success": 1.0, "partial": 0.5, "failure": 0.0}
MARKER_COL = 4  # the current-k_f marker's column in `sweep_data`
SWEEP_SERIES: tuple[up.Series, ...] = (
    {"label": "k_f (m/N)"},
    {"label": "outcome", "stroke": "#2f6fe4", "width": 1.5, "points": {"show": True, "size": 5}},
    {"label": "range lo", "stroke": "transparent", "width": 0},
    {"label": "permissible", "stroke": "transparent", "width": 0},
    {"label": "current k_f", "stroke": CURSOR_COLOR, "width": 2.0, "scale": "marker"},
    {"label": "force error (RMS |f_replay - f_demo| / RMS |f_demo|)", "scale": "err",
     "stroke": "#dc2626", "width": 1.5, "points": {"show": True, "size": 4}},
)  # fmt: skip
SWEEP_AXES: tuple[up.Axis, ...] = (
    {"label": "k_f (m/N)"},
    {"label": "outcome", "splits": (0.0, 0.5, 1.0), "values": ("failure", "partial", "success"),
     "size": 62},
    {"scale": "err", "side": 1, "label": "force error", "grid": {"show": False}},
)  # fmt: skip


def sweep_data(
    trials: list, k_min: float | None, k_max: float | None, k_f: float
) -> tuple[np.ndarray, ...]:
    """Chart columns: k_f, outcome score (SCORE), the range band's two edges, the
    marker at `k_f` (a vertical stroke on its own 0-1 scale, hidden below it elsewhere)
    and each trial's force error (NaN where a trial has none, and at the marker)."""
    rows = sorted(trials, key=lambda r: r[0])
    x = np.array([float(r[0]) for r in rows])
    score = np.array([SCORE.get(r[1], 0.0) for r in rows])
    hi = k_max if k_max is not None else -1.0
    inside = ((x >= (k_min or 0.0)) & (x <= hi)).astype(float)
    error = np.array([trial_error(r) for r in rows])
    cols = [score, np.zeros(len(x)), inside, np.full(len(x), -1.0), error]
    out = list(with_cursor(x, cols, MARKER_COL - 1, k_f))
    i = int(np.searchsorted(x, k_f, side="right"))  # where the marker's samples went
    out[-1][i : i + 3] = np.nan  # uPlot draws no error point for them
    return tuple(out)


def trial_error(trial: list) -> float:
    """A sweep trial's force error ([k_f, label, reason, fidelity]), NaN without one."""
    e = force_error(trial[3]) if len(trial) > 3 else None
    return np.nan if e is None else float(e)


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
        self.k_f_slider = gui.add_slider("k_f (m/N)", *K_F_RANGE, K_F_STEP, K_F_DEFAULT)
        self.k_f_field = CheckedField(
            server, "k_f exact (m/N)", K_F_DEFAULT, field_adapter(ReplayParams, "k_f")
        )
        with gui.add_folder("Stage 2 replay"):
            self.images = gui.add_checkbox(
                "with wrist images", False, hint="record the wrist camera (rgb policies need it)"
            )
            self.replay_button = gui.add_button("Run Stage 2", icon=viser.Icon.PLAYER_PLAY)
            self.replay_all_button = gui.add_button(
                "Replay all", icon=viser.Icon.PLAYER_TRACK_NEXT, hint="every successful demo"
            )
            self.replay_progress = JobProgress(server)
        with gui.add_folder("k_f sensitivity"):
            self.sweep_step = CheckedField(
                server, "Sweep step (m/N)", SweepParams.model_fields["step"].default,
                field_adapter(SweepParams, "step"),
                hint="0.0001 is the paper's; 0.002 gives a coarse range in a fraction of the time",
            )  # fmt: skip
            self.sweep_button = gui.add_button("Sweep k_f", icon=viser.Icon.ADJUSTMENTS_HORIZONTAL)
            self.sweep_progress = JobProgress(server)
            self.sweep_result = gui.add_markdown("")
            self.sweep_chart: viser.GuiUplotHandle | None = None
            self._sweep_folder = gui.add_folder("Sweep plot", visible=False)
        self._sweep: dict | None = None
        self._wire()

    @property
    def k_f(self) -> float:
        """The k_f shown (m/N); ConfigError when the field holds an invalid value."""
        return float(self.k_f_field.value())

    def _wire(self) -> None:
        @self.k_f_slider.on_update
        def _(event) -> None:
            if event.client_id is not None:
                k_f = round(float(event.target.value), 6)
                self.k_f_field.set(k_f)
                self._k_f_changed(k_f)

        @self.k_f_field.on_valid
        def _(k_f: float) -> None:
            self.k_f_slider.value = k_f  # type: ignore[misc]
            self._k_f_changed(k_f)

        @self.replay_button.on_click
        def _(_event) -> None:
            self.run_stage2()

        @self.replay_all_button.on_click
        def _(_event) -> None:
            self.replay_all()

        @self.sweep_button.on_click
        def _(_event) -> None:
            self.run_sweep()

    def set_k_f(self, k_f: float) -> None:
        """Set k_f (m/N) as a user would (the recommendation's button): the field, the
        slider, the targets and the sweep's marker follow."""
        self.k_f_field.set(k_f)
        self.k_f_slider.value = k_f  # type: ignore[misc]
        self._k_f_changed(k_f)

    def _k_f_changed(self, k_f: float) -> None:
        self.c.set_k_f(k_f)
        sweep, chart = self._sweep, self.sweep_chart
        if sweep is not None and chart is not None:
            chart.data = sweep_data(sweep["trials"], sweep["k_min"], sweep["k_max"], k_f)

    # -- replay ------------------------------------------------------------------------

    def run_stage2(self) -> JobRecord | None:
        """Submit the replay job for the loaded demo; None (and a message) if there is none."""
        demo = self.c.stage1_track()
        if demo is None:
            self.replay_progress.fail("Load a Stage-1 (kinesthetic) recording to replay it.")
            return None
        ref = {"task": demo.task, "id": demo.id}
        return self._submit_replay({"recording": ref}, self._replay_done)

    def _submit_replay(self, params: dict, on_done) -> JobRecord | None:
        """Submit a `replay` job at the k_f shown (with wrist images when the box is
        ticked) and follow it; an invalid k_f is shown and nothing runs."""
        images = bool(self.images.value)
        return self.replay_progress.follow(
            self.jobs,
            lambda: self.jobs.submit("replay", {**params, "k_f": self.k_f, "images": images}),
            on_done,
        )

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

    def replay_all(self) -> JobRecord | None:
        """Submit the batch replay of the loaded demo's task (its successful demos)."""
        demo = self.c.stage1_track()
        if demo is None:
            self.replay_progress.fail("Load a Stage-1 recording: Replay all replays its task.")
            return None
        params = {"task": demo.task, "label": "success"}
        return self._submit_replay(params, self._replay_all_done)

    def _replay_all_done(self, job: JobRecord) -> None:
        if job.state != "succeeded" or not job.result:
            self.c.notify("Replay all did not run", job.message or job.state, error=True)
            return
        r = job.result
        n = r.get("n", 0)
        said = ", ".join(f"{k} {label}" for label, k in r.get("counts", {}).items() if k)
        self.replay_progress.status.content = (
            f"**Replayed {n} demo{'' if n == 1 else 's'}** at k_f = {r.get('k_f', 0):g} m/N: {said}"
        )

    # -- sweep -------------------------------------------------------------------------

    def run_sweep(self) -> JobRecord | None:
        demo = self.c.stage1_track()
        if demo is None:
            self.sweep_progress.fail("Load a Stage-1 (kinesthetic) recording to sweep k_f on it.")
            return None
        ref = {"task": demo.task, "id": demo.id}
        return self.sweep_progress.follow(
            self.jobs,
            lambda: self.jobs.submit("sweep", {"recording": ref, "step": self.sweep_step.value()}),
            self._sweep_done,
        )

    def _sweep_done(self, job: JobRecord) -> None:
        if job.state != "succeeded" or not job.result:
            self.c.notify("k_f sweep did not finish", job.message or job.state, error=True)
            return
        self.show_sweep(job.result)

    def show_sweep(self, result: dict) -> None:
        """Plot a sweep result: outcome per k_f, the permissible range, the current k_f."""
        k_min, k_max = result.get("k_min"), result.get("k_max")
        if k_max is None:
            self.sweep_result.content = "**No permissible k_f**: the default 0.0045 already fails."
        else:
            self.sweep_result.content = f"**Permissible k_f: [{k_min:.4f}, {k_max:.4f}] m/N**"
        trials = result.get("trials", [])
        if not trials:
            return
        errors = {float(r[0]): trial_error(r) for r in trials}
        if any(np.isfinite(e) for e in errors.values()):
            best = min((k for k, e in errors.items() if np.isfinite(e)), key=errors.__getitem__)
            self.sweep_result.content += (
                f"  \nleast force error {errors[best]:.0%} at k_f = {best:g}"
            )
        self._sweep = {"trials": trials, "k_min": k_min, "k_max": k_max}
        try:
            k_f = self.k_f
        except DexForceError:
            k_f = K_F_DEFAULT
        bands: tuple[up.Band, ...] = ({"series": (3, 2), "fill": "rgba(40,185,95,0.25)"},)
        if self.sweep_chart is not None:
            self.sweep_chart.remove()
        self._sweep_folder.visible = True
        with self._sweep_folder:
            self.sweep_chart = self.server.gui.add_uplot(
                sweep_data(trials, k_min, k_max, k_f), SWEEP_SERIES, bands=bands,
                axes=SWEEP_AXES, legend={"show": False}, height=170, aspect=1.8,
                scales={"x": {"time": False}, "y": {"auto": False, "range": (-0.08, 1.08)},
                        "marker": {"auto": False, "range": (0.0, 1.0)}, "err": {"auto": True}},
            )  # fmt: skip
