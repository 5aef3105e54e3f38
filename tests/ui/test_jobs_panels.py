"""Stage 2, the k_f sweep and training through the page's job panels (real worker processes)."""

from __future__ import annotations

import numpy as np
from ui_fake_jobs import FAILING_TRAIN
from ui_testlib import DEMO, TASK, eventually

from server.job_kinds import default_kinds
from studio_ui.tuning import TuningPanel


def test_run_stage2_loads_the_replay_beside_its_source(studio, probe):
    studio.load_recording(TASK, DEMO)
    train = studio.training
    assert not any(o.startswith("rgb") for o in train.observation.options)  # no images yet
    assert train.images_hint.visible and "with wrist images" in train.images_hint.content
    probe.set_gui(studio.tuning.k_f_field.input, "0.005")
    eventually(lambda: studio.k_f == 0.005, what="k_f")
    probe.set_gui(studio.tuning.images, True)
    eventually(lambda: studio.tuning.images.value, what="with wrist images")
    probe.click(studio.tuning.replay_button)
    pb = eventually(
        lambda: studio.playback if studio.playback.primary.stage == "replay" else None,
        timeout=60,
        what="the replay to load",
    )
    assert pb.companion is not None and pb.companion.id == DEMO
    assert pb.primary.meta.k_f == 0.005
    assert pb.primary.has_images  # what rgb policies train on
    eventually(lambda: "rgb_ft" in train.observation.options, what="rgb offered")
    assert not train.images_hint.visible
    assert "Stage 2: success" in studio.tuning.replay_progress.status.content
    assert studio.tuning.replay_progress.bar.value == 100.0
    eventually(lambda: studio.scene.stage2["ff"].visible, what="Stage-2 fingertips shown")
    t = pb.t
    np.testing.assert_allclose(  # blue: Stage 1 (the source); green: Stage 2 (the replay)
        studio.scene.tips["ff"].position, pb.companion.arrays["x_o"][pb.companion.index(t), 0]
    )
    np.testing.assert_allclose(
        studio.scene.stage2["ff"].position, pb.primary.arrays["x_o"][pb.primary.index(t), 0]
    )

    def both_stages_plotted() -> bool:  # the chart is rebuilt on the frame thread
        labels = [s["label"] for s in studio.timeline.chart.series]
        return "|f| ff (Stage 2)" in labels and "|f| ff (Stage 1)" in labels

    eventually(both_stages_plotted, what="both stages' forces in the chart")
    fid = pb.primary.meta.extra["fidelity"]  # stored by the replay job, shown in the header
    assert fid["available"]
    eventually(
        lambda: f"{fid['fingers']['ff']['rms_error_n']:.2f} N" in studio.timeline.readout.content,
        what="fidelity",
    )


def test_replay_all_replays_the_tasks_successful_demos(studio, probe):
    probe.click(studio.tuning.replay_all_button)  # nothing loaded yet: says what to do
    eventually(
        lambda: "Load a Stage-1" in studio.tuning.replay_progress.status.content, what="hint"
    )
    studio.load_recording(TASK, DEMO)
    probe.click(studio.tuning.replay_all_button)
    status = studio.tuning.replay_progress.status
    eventually(lambda: "Replayed 1 demo**" in status.content, timeout=90, what="the counts")
    assert "1 success" in status.content and "k_f = 0.0045" in status.content
    (made,) = studio.services.store.list(task=TASK, stage="replay")
    assert made.meta.source_id == DEMO


def test_sweep_result_is_plotted_with_its_range_and_force_error(studio):
    panel: TuningPanel = studio.tuning
    fid = [{"available": True, "overall": {"rel_error": e}} for e in (0.3, 0.5)]
    trials = [
        [0.004, "success", "", fid[0]],
        [0.0045, "success", "", fid[1]],
        [0.005, "partial", "", {"available": False, "reason": "stopped early"}],
    ]
    panel.show_sweep({"k_min": 0.004, "k_max": 0.0045, "default_ok": True, "trials": trials})
    assert "[0.0040, 0.0045]" in panel.sweep_result.content
    assert "least force error 30% at k_f = 0.004" in panel.sweep_result.content
    x, score, lo, inside, marker, error = map(np.asarray, panel.sweep_chart.data)
    top = int(np.argmax(marker))  # three inserted samples draw the current-k_f marker
    trial = np.ones(len(x), dtype=bool)
    trial[top - 1 : top + 2] = False
    np.testing.assert_allclose(x[trial], [0.004, 0.0045, 0.005])
    np.testing.assert_allclose(score[trial], [1.0, 1.0, 0.5])
    np.testing.assert_allclose(inside[trial], [1.0, 1.0, 0.0])
    np.testing.assert_allclose(error[trial], [0.3, 0.5, np.nan])  # one k_f axis for both
    assert np.isnan(error[~trial]).all()  # the marker's samples draw no error point
    assert panel.sweep_chart.series[5]["scale"] == "err"
    assert np.all(x[~trial] == studio.k_f) and marker[top] == 1.0
    labels = [a.get("label") for a in panel.sweep_chart.axes]
    assert labels == ["k_f (m/N)", "outcome", "force error"]
    assert panel.sweep_chart.axes[1]["values"] == ("failure", "partial", "success")
    panel.k_f_field.input.value = "0.0042"
    panel._k_f_changed(panel.k_f)  # as a user's edit does: the marker follows
    x, *_, marker, _ = map(np.asarray, panel.sweep_chart.data)
    assert x[int(np.argmax(marker))] == 0.0042


def test_stage2_without_a_demo_says_what_to_do(studio, probe):
    probe.click(studio.tuning.replay_button)
    eventually(
        lambda: "Load a Stage-1" in studio.tuning.replay_progress.status.content, what="hint"
    )


def test_a_train_job_that_cannot_run_shows_why(studio, probe):
    probe.set_gui(studio.training.task, TASK)
    probe.set_gui(studio.training.train_buttons, "train")
    status = studio.training.train_progress.status
    eventually(lambda: "⚠" in status.content, timeout=30, what="the failure message")
    # No Stage-2 recordings yet: refused up front, with the reason.
    assert "no Stage-2 (replay) recordings" in status.content


def test_train_panel_shows_loss_eta_and_the_failure(studio_factory):
    kinds = default_kinds()
    kinds.register(FAILING_TRAIN)
    studio = studio_factory(kinds)
    panel = studio.training
    panel.epochs.set(4)
    panel.goal.value = False
    job = panel.train()
    assert job.params["epochs"] == 4 and job.params["goal"] is False  # the form's values
    eventually(lambda: panel.loss_chart is not None, timeout=30, what="a loss curve")
    eventually(lambda: "ETA" in panel.train_progress.status.content or panel._job.done, what="ETA")
    job = studio.services.jobs.wait(job.id, timeout=30)
    assert job.state == "failed"
    eventually(lambda: "ran out of data" in panel.train_progress.status.content, what="why")
    assert "⚠" in panel.train_progress.status.content
    x, loss = panel.loss_chart.data
    assert len(loss) >= 2 and np.all(np.diff(loss) < 0)  # the reported losses, in order
