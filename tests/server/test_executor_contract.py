"""One contract for every executor (local processes, Ray): succeed, fail, cancel, crash,
and a real k_f sweep, each through the JobRunner that the server uses."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from server_test_jobs import TEST_KINDS

from dexforce_core.pipeline import collect
from server.executor import Executor, LocalExecutor
from server.job_kinds import JobContext, default_kinds
from server.jobs import JobRunner


@pytest.fixture(params=["local", "ray"])
def runner(request, data_dir: Path):
    executor: Executor
    if request.param == "ray":
        request.getfixturevalue("ray_cluster")
        from server.ray_executor import RayExecutor

        executor = RayExecutor()  # joins the session's cluster (the probe: test_ray_server)
    else:
        executor = LocalExecutor()
    kinds = default_kinds()
    for kind in TEST_KINDS:
        kinds.register(kind)
    r = JobRunner(
        JobContext(data_dir, recordings=lambda task, stage: []),
        max_workers=2,
        kinds=kinds,
        executor=executor,
    )
    r.start()
    yield r
    r.stop()


def test_a_result_succeeds_after_visible_progress(runner: JobRunner) -> None:
    job = runner.submit("sleep", {"steps": 8, "dt": 0.15})
    seen = set()
    while not (job := runner.get(job.id)).done:
        seen.add(round(job.progress, 2))
        time.sleep(0.02)
    assert job.state == "succeeded", job.message
    assert job.result["steps"] == 8 and job.progress == 1.0
    assert len(seen - {0.0, 1.0}) >= 2  # intermediate progress came through


def test_a_job_error_fails_with_its_cause(runner: JobRunner) -> None:
    job = runner.wait(runner.submit("crash", {"how": "raise"}).id, timeout=60)
    assert job.state == "failed" and "ValueError: bad luck" in job.message


def test_cancel_mid_run_gives_cancelled(runner: JobRunner) -> None:
    job = runner.submit("sleep", {"steps": 1000, "dt": 0.1})
    deadline = time.monotonic() + 60
    while runner.get(job.id).progress == 0:
        assert time.monotonic() < deadline
        time.sleep(0.02)
    t = time.monotonic()
    runner.cancel(job.id)
    job = runner.wait(job.id, timeout=30)
    assert job.state == "cancelled" and time.monotonic() - t < 15


def test_a_crashed_worker_fails_the_job_and_the_next_job_runs(runner: JobRunner) -> None:
    job = runner.wait(runner.submit("crash", {"how": "exit"}).id, timeout=60)
    assert job.state == "failed" and "worker crashed" in job.message
    assert runner.wait(runner.submit("sleep", {"steps": 1, "dt": 0}).id, 60).state == "succeeded"


def test_a_sweep_job_runs_its_replays_on_the_executors_backend(
    runner: JobRunner, data_dir: Path, request
) -> None:
    (demo,) = collect("slide_cube", 1, 0, data_dir, workers=1)["recordings"]
    ref = {"task": "slide_cube", "id": Path(demo).stem}
    job = runner.wait(runner.submit("sweep", {"recording": ref, "step": 0.001}).id, 300)
    assert job.state == "succeeded", job.message
    result = job.result
    assert result["default_ok"] and result["k_min"] < 0.0045 < result["k_max"]
    assert len(result["trials"]) == round((result["k_max"] - result["k_min"]) / 0.001) + 3
    # a job on Ray fans its replays out as Ray tasks: its code did not choose
    assert result["backend"] == request.node.callspec.params["runner"]
    assert result["workers"] == 2
