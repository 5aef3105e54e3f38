"""JobRunner over real worker processes and SQLite: lifecycle, cancel, crash, restart."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from proc_testlib import alive
from server_test_jobs import TEST_KINDS, NoParams

from dexforce_core.errors import ConfigError
from server.job_kinds import JobContext, JobKind, default_kinds
from server.jobdb import JobDB, JobRecord
from server.jobs import JobRunner, JobStateError


@pytest.fixture
def runner(data_dir: Path):
    kinds = default_kinds()
    for kind in TEST_KINDS:
        kinds.register(kind)
    r = JobRunner(
        JobContext(data_dir, recordings=lambda task, stage: []), max_workers=2, kinds=kinds
    )
    r.start()
    yield r
    r.stop()


def test_job_reports_progress_and_result(runner: JobRunner) -> None:
    job = runner.submit("sleep", {"steps": 5, "dt": 0.05})
    assert job.state in ("queued", "running")
    seen = set()
    while not (job := runner.get(job.id)).done:
        seen.add(round(job.progress, 1))
        time.sleep(0.02)
    assert job.state == "succeeded", job.message
    assert job.progress == 1.0 and job.result["steps"] == 5
    assert len(seen - {0.0}) >= 2  # intermediate progress was visible
    assert job.started is not None and job.finished >= job.started >= job.created


def test_cancel_stops_the_worker(runner: JobRunner) -> None:
    job = runner.submit("sleep", {"steps": 1000, "dt": 0.05})
    while runner.get(job.id).progress == 0:
        time.sleep(0.02)
    t = time.monotonic()
    runner.cancel(job.id)
    job = runner.wait(job.id, timeout=10)
    assert job.state == "cancelled"
    assert time.monotonic() - t < 5
    with pytest.raises(JobStateError):
        runner.cancel(job.id)


def test_cancel_also_stops_the_jobs_own_children(runner: JobRunner, tmp_path: Path) -> None:
    pid_file = tmp_path / "child.pid"
    job = runner.submit("parent", {"pid_file": str(pid_file)})
    deadline = time.monotonic() + 30
    while not pid_file.exists() or not pid_file.read_text():
        assert time.monotonic() < deadline
        time.sleep(0.02)
    child = int(pid_file.read_text())
    runner.cancel(job.id)
    assert runner.wait(job.id, timeout=10).state == "cancelled"
    deadline = time.monotonic() + 5
    while alive(child):
        assert time.monotonic() < deadline, "the job's child process survived cancel"
        time.sleep(0.05)


def test_at_most_max_workers_run_and_queued_jobs_cancel(runner: JobRunner) -> None:
    jobs = [runner.submit("sleep", {"steps": 200, "dt": 0.05}) for _ in range(3)]
    states = [runner.get(j.id).state for j in jobs]
    assert states.count("running") == 2 and states[2] == "queued"
    assert runner.cancel(jobs[2].id).state == "cancelled"
    runner.cancel(jobs[0].id)
    runner.cancel(jobs[1].id)
    assert [runner.wait(j.id, 10).state for j in jobs] == ["cancelled"] * 3


@pytest.mark.parametrize("how", ["segfault", "exit", "raise"])
def test_crashing_worker_marks_the_job_failed(runner: JobRunner, how: str) -> None:
    job = runner.wait(runner.submit("crash", {"how": how}).id, timeout=30)
    assert job.state == "failed"
    expected = {"segfault": "SIGSEGV", "exit": "code 3", "raise": "ValueError: bad luck"}[how]
    assert expected in job.message
    assert runner.wait(runner.submit("sleep", {"steps": 1, "dt": 0}).id, 30).state == "succeeded"


def test_results_link_outputs_relative_to_the_data_dir(runner: JobRunner) -> None:
    job = runner.wait(runner.submit("write", {}).id, timeout=60)
    assert job.state == "succeeded", job.message
    assert job.result["recording"] == "slide_cube/made-by-job.mcap"
    assert job.result["outputs"]["recordings"] == [
        {"task": "slide_cube", "id": "made-by-job", "path": "slide_cube/made-by-job.mcap"}
    ]
    assert job.result["outside"] == "/etc/hostname"  # not a data-dir output: left alone


def test_unavailable_function_fails_with_a_message(runner: JobRunner) -> None:
    """A kind whose function is missing from the installation fails with a clear message."""
    runner.kinds.register(
        JobKind("later", NoParams, "dexforce_core.not_yet:train", lambda p, c: {})
    )
    job = runner.wait(runner.submit("later", {}).id, timeout=60)
    assert job.state == "failed"
    assert "dexforce_core.not_yet:train is not available" in job.message


def test_invalid_parameters_raise_config_error(runner: JobRunner) -> None:
    with pytest.raises(ConfigError, match="k_f"):
        runner.submit("replay", {"recording": {"task": "t", "id": "x"}, "k_f": float("nan")})
    with pytest.raises(ConfigError, match="known tasks: .*slide_cube"):
        runner.submit("collect", {"task": "no_such_task"})
    with pytest.raises(ConfigError, match="no recording"):
        runner.submit("replay", {"recording": {"task": "slide_cube", "id": "missing"}})
    with pytest.raises(ConfigError, match="unknown job kind"):
        runner.submit("dance", {})


def test_restart_marks_running_jobs_interrupted(data_dir: Path) -> None:
    db = JobDB(data_dir / "studio.sqlite")
    now = time.time()
    for state in ("running", "queued", "succeeded"):
        db.put(JobRecord(id=state, kind="sleep", params={}, state=state, created=now, started=now))
    db.close()
    runner = JobRunner(JobContext(data_dir, recordings=lambda t, s: []), max_workers=1)
    runner.start()
    try:
        assert runner.get("running").state == "interrupted"
        assert runner.get("queued").state == "interrupted"
        assert runner.get("succeeded").state == "succeeded"
        assert "interrupted" in runner.get("running").message
    finally:
        runner.stop()


def test_stopping_the_server_interrupts_its_jobs(data_dir: Path) -> None:
    kinds = default_kinds()
    for kind in TEST_KINDS:
        kinds.register(kind)
    runner = JobRunner(JobContext(data_dir, recordings=lambda t, s: []), max_workers=1, kinds=kinds)
    runner.start()
    job = runner.submit("sleep", {"steps": 1000, "dt": 0.05})
    while runner.get(job.id).state != "running":
        time.sleep(0.01)
    runner.stop()
    restarted = JobRunner(JobContext(data_dir, recordings=lambda t, s: []), max_workers=1)
    restarted.start()
    try:
        assert restarted.get(job.id).state == "interrupted"
    finally:
        restarted.stop()
