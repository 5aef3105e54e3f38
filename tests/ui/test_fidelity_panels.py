"""Force fidelity on the timeline, and the k_f recommendation in the k_f tab (real jobs)."""

from __future__ import annotations

from pathlib import Path

from ui_testlib import DEMO, TASK, eventually

from dexforce_core.control import force_informed_targets
from dexforce_core.fidelity import Forces, fidelity_report
from dexforce_core.pipeline import load_demo, replay_targets, write_episode
from dexforce_core.recording.paths import new_recording_file, recording_file
from dexforce_core.tasks import TaskEnv
from studio_ui.timeline import fidelity_line


def _replay_without_report(data_dir: Path, source_id: str) -> tuple[str, dict]:
    """A real replay of the session demo, written without a stored fidelity report (as
    an imported one would be), naming `source_id` as its demo; and the report it has."""
    env = TaskEnv(TASK)
    demo = load_demo(recording_file(data_dir, TASK, DEMO))
    ep = replay_targets(env, demo.init, force_informed_targets(demo.x_o, demo.f))
    path = new_recording_file(data_dir, TASK, "replay", 0)
    write_episode(ep, env, path, stage="replay", seed=0, source_id=source_id, k_f=0.0045)
    report = fidelity_report(Forces.of(demo.arrays, ("ff",)), Forces.of(ep.arrays, ("ff",)))
    return path.stem, report


def test_timeline_overlays_both_stages_and_heads_them_with_the_fidelity(studio, data_dir):
    rep_id, report = _replay_without_report(data_dir, DEMO)
    pb = studio.load_recording(TASK, rep_id)
    assert pb.companion is not None and pb.companion.id == DEMO
    line = fidelity_line(report)  # measured on the two loaded tracks
    assert report["available"] and f"{report['fingers']['ff']['rms_error_n']:.2f} N" in line
    eventually(lambda: line in studio.timeline.readout.content, what="the fidelity header")
    labels = [s["label"] for s in studio.timeline.chart.series]
    assert "|f| ff (Stage 2)" in labels and "|f| ff (Stage 1)" in labels


def test_a_replay_whose_demo_is_gone_loads_and_says_fidelity_is_unavailable(studio, data_dir):
    rep_id, _ = _replay_without_report(data_dir, "deleted-demo")
    pb = studio.load_recording(TASK, rep_id)
    assert pb.primary.id == rep_id and pb.companion is None
    eventually(
        lambda: (
            "force fidelity unavailable: its demo slide_cube/deleted-demo"
            in studio.timeline.readout.content
        ),
        what="why the fidelity is missing",
    )


def test_recommend_job_shows_the_recommendation_and_its_button_sets_k_f(studio, probe):
    panel = studio.recommend
    probe.set_gui(panel.task, TASK)
    probe.set_gui(panel.n, 1)
    probe.set_gui(panel.step, 0.004)
    eventually(lambda: (panel.task.value, panel.n.value) == (TASK, 1), what="the form")
    eventually(lambda: panel.step.value == 0.004, what="the step")
    assert panel.set_button.disabled and "No recommendation" in panel.result.content
    probe.click(panel.button)
    eventually(lambda: panel.recommended is not None, timeout=150, what="the recommendation")
    (job,) = studio.services.jobs.list(kind="recommend")
    best = job.result["recommended"]
    lo, hi = job.result["intersection"]
    assert job.state == "succeeded" and lo <= best <= hi and panel.recommended == best
    assert f"Recommended k_f = {best:g} m/N" in panel.result.content
    assert panel.set_button.label == f"Set k_f = {best:g}" and not panel.set_button.disabled
    probe.click(panel.set_button)
    eventually(lambda: studio.k_f == best, what="k_f set")
    assert studio.tuning.k_f_slider.value == best
    # Loading a recording of the task shows the task's cached recommendation.
    panel.result.content = ""
    studio.load_recording(TASK, DEMO)
    assert "cached" in panel.result.content and f"{best:g}" in panel.result.content
