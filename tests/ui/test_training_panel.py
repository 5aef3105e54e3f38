"""The Train panel follows one job (the one Cancel acts on), offers only trained runs,
shows one ETA and clears stale results."""

from __future__ import annotations

import json

import numpy as np
import pytest
from ui_fake_jobs import SLOW_TRAIN
from ui_testlib import TASK, eventually

from dexforce_core.errors import ConfigError
from server.job_kinds import default_kinds
from studio_ui.jobs_view import status_text


def test_two_trainings_the_panel_follows_and_cancels_the_newer(studio_factory):
    kinds = default_kinds()
    kinds.register(SLOW_TRAIN)
    studio = studio_factory(kinds)
    panel, jobs = studio.training, studio.services.jobs
    panel.epochs.set(300)
    first = panel.train()
    eventually(lambda: panel.loss_chart is not None, timeout=30, what="the first loss curve")
    panel.epochs.set(200)
    second = panel.train()
    assert first is not None and second is not None and first.id != second.id
    eventually(lambda: jobs.get(second.id).progress > 0.05, timeout=30, what="the second runs")
    for _ in range(10):  # the older job's updates never take the panel back
        assert panel.job is not None and panel.job.id == second.id
        assert "/200" in panel.train_progress.status.content
        eventually(lambda: panel.loss_chart is not None and len(panel.loss_chart.data[1]) >= 2)
        _, loss = panel.loss_chart.data
        epochs = np.asarray(panel.loss_chart.data[0])
        np.testing.assert_allclose(loss, 0.2 / np.maximum(epochs, 1), rtol=0.2)  # job 2's
    panel.cancel()
    assert jobs.wait(second.id, timeout=20).state == "cancelled"
    assert jobs.get(first.id).state == "running"  # the older one was not touched
    eventually(lambda: "cancelled" in panel.train_progress.status.content, what="cancelled")
    jobs.cancel(first.id)
    jobs.wait(first.id, timeout=20)


def test_one_eta_the_jobs_own():
    from server.jobdb import JobRecord

    job = JobRecord(
        "j", "train", {}, "running", created=0.0, started=0.0, progress=0.5,
        message="epoch=5/10 loss=0.1 eta_s=79",
    )  # fmt: skip
    text = status_text(job, now=1000.0)  # extrapolation would say ~17 min
    assert "ETA 1 min 19 s" in text and "eta_s" not in text and "17 min" not in text


def test_only_runs_with_a_checkpoint_are_offered(studio):
    policies = studio.services.settings.data_dir / "policies"
    (policies / "cancelled").mkdir(parents=True)
    (policies / "cancelled" / "run.json").write_text(json.dumps({"task": TASK}))
    done = policies / "trained"
    done.mkdir()
    for name in ("run.json", "config.json", "model.safetensors"):
        (done / name).write_text("{}")
    panel = studio.training
    panel.refresh_runs()
    assert panel.run_name.options == ("trained",)
    panel.eval_result.content = "**success** 3 · **partial** 0 · **failure** 0"
    with pytest.raises(ConfigError, match="no checkpoint"):  # the job refuses it too (REST 422)
        studio.services.jobs.submit("evaluate", {"run": "cancelled", "n": 1})
    panel.n_rollouts.input.value = "0"
    assert panel.evaluate() is None
    assert panel.eval_result.content == ""  # the previous result is not left standing
