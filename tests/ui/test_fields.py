"""Typed fields validate exactly as REST does: the message beside the field, no coercion,
and nothing runs with a value other than the one shown."""

from __future__ import annotations

from ui_testlib import DEMO, TASK, eventually

from dexforce_core.control import K_F_DEFAULT


def test_bad_k_f_is_refused_beside_the_field_and_stage2_does_not_run(studio, probe):
    studio.load_recording(TASK, DEMO)
    field = studio.tuning.k_f_field
    for text, why in (("-0.01", "greater than or equal to 0"), ("1e6", "less than or equal")):
        probe.set_gui(field.input, text)
        eventually(lambda why=why: why in field.error.content, what=f"the error for {text}")
        assert field.error.visible and field.input.value == text  # shown as typed
        assert studio.k_f == K_F_DEFAULT  # not coerced into something else
        assert studio.tuning.k_f_slider.value == K_F_DEFAULT
    assert studio.tuning.run_stage2() is None  # nothing runs with a value not shown
    assert "k_f" in studio.tuning.replay_progress.status.content
    assert studio.services.jobs.list() == []
    probe.set_gui(field.input, "0.03")  # valid and beyond the old slider's 0.02
    eventually(lambda: studio.k_f == 0.03, what="k_f 0.03")
    assert not field.error.visible and studio.tuning.k_f_slider.value == 0.03


def test_bad_seed_epochs_and_rollouts_are_refused(studio, probe):
    live = studio.live
    before = eventually(
        lambda: studio.services.live.snapshot().task and studio.services.live.snapshot()
    )
    for text in ("-5", "abc"):
        probe.set_gui(live.seed.input, text)
        eventually(lambda: live.seed.error.visible, what=f"the seed error for {text}")
        live.status.content = ""
        probe.click(live.reset_button)
        eventually(lambda: "⚠ Seed:" in live.status.content, what="reset refused")
    assert studio.services.live.snapshot().version == before.version  # no reset happened
    train = studio.training
    probe.set_gui(train.epochs.input, "-3")
    eventually(lambda: "greater than or equal to 1" in train.epochs.error.content, what="epochs")
    assert train.train() is None and "Epochs:" in train.train_progress.status.content
    probe.set_gui(train.n_rollouts.input, "0")
    eventually(lambda: train.n_rollouts.error.visible, what="rollouts")
    assert train.evaluate() is None
    assert studio.services.jobs.list() == []


def test_a_negative_trim_start_is_shown_and_refused(studio, probe):
    studio.load_recording(TASK, DEMO)
    panel = studio.annotate
    probe.set_gui(panel.trim_start.input, "-10")
    eventually(lambda: panel.trim_start.error.visible, what="the trim error")
    assert panel.trim_start.input.value == "-10"
    panel.save()
    assert "-10" in panel.status.content or "trim" in panel.status.content
    assert studio.services.store.reader(TASK, DEMO).trim is None  # nothing was written
