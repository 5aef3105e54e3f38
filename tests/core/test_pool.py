"""The episode pool: one contract over the calling process, forked workers and Ray."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pool_fns
import pytest
from proc_testlib import alive

from dexforce_core.errors import ConfigError
from dexforce_core.pool import (
    WorkerCrashedError,
    local_cpus,
    open_pool,
    resolve_backend,
)

SETUPS = {"inline": ("local", 1), "local-2": ("local", 2), "ray-2": ("ray", 2)}


@pytest.fixture(params=list(SETUPS))
def setup(request) -> tuple[str, int]:
    backend, workers = SETUPS[request.param]
    if backend == "ray":
        request.getfixturevalue("ray_cluster")
    return backend, workers


def test_map_returns_results_in_item_order_whatever_the_backend(setup) -> None:
    backend, workers = setup
    seen: list[int] = []
    with open_pool(pool_fns.make_state, (5,), workers=workers, backend=backend) as pool:
        assert (pool.backend, pool.workers) == (backend, workers)
        out = pool.map(pool_fns.square_plus, range(12), on_done=lambda i, v: seen.append(i))
    assert [r["value"] for r in out] == [x * x + 5 for x in range(12)]
    assert sorted(seen) == list(range(12))
    # The initialiser ran once per worker process, never once per item.
    by_pid: dict[int, set[str]] = {}
    for r in out:
        by_pid.setdefault(r["pid"], set()).add(r["init_id"])
    assert all(len(ids) == 1 for ids in by_pid.values())
    assert len(by_pid) <= max(workers, 2)  # Ray may use any of its 2 worker processes
    if backend == "local" and workers == 1:
        assert set(by_pid) == {os.getpid()}  # one worker: the calling process itself
    if backend == "local" and workers == 2:
        assert os.getpid() not in by_pid and len(by_pid) == 2


def test_an_items_error_comes_back_with_its_type_and_the_pool_goes_on(setup) -> None:
    backend, workers = setup
    with (
        open_pool(pool_fns.make_state, (0,), workers=workers, backend=backend) as pool,
        pytest.raises(ConfigError, match="item 3 is not allowed"),
    ):
        pool.map(pool_fns.bad_item, range(6))
    with open_pool(pool_fns.make_state, (0,), workers=workers, backend=backend) as pool:
        tickets = [pool.submit(pool_fns.bad_item, x) for x in (2, 3, 4)]
        done = {d.ticket: d for d in (pool.next_done() for _ in tickets)}
        assert [done[t].value for t in (tickets[0], tickets[2])] == [2, 4]
        assert isinstance(done[tickets[1]].error, ConfigError)
        assert pool.map(pool_fns.square_plus, [3])[0]["value"] == 9


def test_a_failing_initialiser_fails_the_items_with_its_error(setup) -> None:
    backend, workers = setup
    if workers == 1:
        with pytest.raises(ConfigError, match="cannot build the state for offset 4"):
            open_pool(pool_fns.failing_init, (4,), workers=1, backend=backend)
        return
    with (
        open_pool(pool_fns.failing_init, (4,), workers=workers, backend=backend) as pool,
        pytest.raises(ConfigError, match="cannot build the state for offset 4"),
    ):
        pool.map(pool_fns.square_plus, range(3))


@pytest.mark.parametrize("backend", ["local", "ray"])
def test_a_crashed_worker_is_reported_and_replaced(backend, request) -> None:
    if backend == "ray":
        request.getfixturevalue("ray_cluster")
    with open_pool(pool_fns.make_state, (0,), workers=2, backend=backend) as pool:
        tickets = [pool.submit(pool_fns.crash_on, x) for x in (0, 1, 2)]
        done = {d.ticket: d for d in (pool.next_done() for _ in tickets)}
        assert isinstance(done[tickets[1]].error, WorkerCrashedError)
        assert "worker crashed" in str(done[tickets[1]].error)
        assert done[tickets[0]].value == 0 and done[tickets[2]].value == 2
        assert [r["value"] for r in pool.map(pool_fns.square_plus, range(4))] == [0, 1, 4, 9]


def test_forked_workers_exit_when_their_caller_is_killed(tmp_path: Path) -> None:
    pids = tmp_path / "pids"
    code = (
        "import sys, time, pool_fns\n"
        "from dexforce_core.pool import open_pool\n"
        "pool = open_pool(pool_fns.make_state, (0,), workers=2, backend='local')\n"
        "out = pool.map(pool_fns.square_plus, range(8))\n"
        f"open({str(pids)!r}, 'w').write(' '.join(str(p) for p in {{r['pid'] for r in out}}))\n"
        "time.sleep(600)\n"
    )
    helpers = str(Path(pool_fns.__file__).parent)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([helpers, os.environ.get("PYTHONPATH", "")])}
    caller = subprocess.Popen([sys.executable, "-c", code], env=env)
    try:
        deadline = time.monotonic() + 60
        while not pids.exists() or not pids.read_text():
            assert time.monotonic() < deadline and caller.poll() is None
            time.sleep(0.05)
        workers = [int(p) for p in pids.read_text().split()]
        assert len(workers) == 2
    finally:
        caller.send_signal(signal.SIGKILL)
        caller.wait()
    deadline = time.monotonic() + 10
    while any(alive(p) for p in workers):
        assert time.monotonic() < deadline, "a pool worker outlived its caller"
        time.sleep(0.05)


def test_backend_and_worker_count_come_from_the_backend(monkeypatch, ray_cluster) -> None:
    monkeypatch.delenv("DEXFORCE_POOL", raising=False)
    assert resolve_backend() == "local"  # a Ray driver is not a Ray worker
    monkeypatch.setenv("DEXFORCE_POOL", "ray")
    assert resolve_backend() == "ray"
    with open_pool(pool_fns.make_state, (0,)) as pool:
        assert pool.workers == ray_cluster.cluster_cpus() == 2
    monkeypatch.setenv("DEXFORCE_POOL", "local")
    with open_pool(pool_fns.make_state, (0,)) as pool:
        assert pool.workers == local_cpus()
    with pytest.raises(ConfigError, match="allowed: local, ray"):
        resolve_backend("dask")
    with pytest.raises(ConfigError, match="workers"):
        open_pool(pool_fns.make_state, (0,), workers=0)
    with pytest.raises(ConfigError, match="with no submitted item"):
        open_pool(pool_fns.make_state, (0,), workers=1).next_done()
