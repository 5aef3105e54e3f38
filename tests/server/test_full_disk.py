"""A disk that fills up while the studio records: the recording ends with a clear error,
what reached the disk is salvaged into a recording, and the server keeps serving.

The disk is simulated at the lowest level the writer reaches: its file is a real file
whose raw writes accept only the bytes the "disk" has left and then fail with ENOSPC,
exactly as a full file system's write(2) does; everything above (buffering, the MCAP
writer, the live session, the HTTP server) is the real thing.
"""

from __future__ import annotations

import builtins
import errno
import io
import os
import time
from pathlib import Path

import pytest
from box_adapter import BoxAdapter

from dexforce_core.errors import StorageError
from dexforce_core.pipeline import kinesthetic_demo, write_episode
from dexforce_core.recording import RecordingReader, salvage
from dexforce_core.tasks import TaskEnv


class Disk:
    """`free` bytes left; files opened through `open` fail with ENOSPC beyond them."""

    def __init__(self, free: int = 1 << 40) -> None:
        self.free = free

    def open(self, path, mode="r", *args, **kwargs):
        if "b" not in mode or "r" in mode:
            return builtins.open(path, mode, *args, **kwargs)
        return io.BufferedWriter(_QuotaFile(self, path, mode.replace("b", "")))


class _QuotaFile(io.FileIO):
    def __init__(self, disk: Disk, path, mode: str) -> None:
        super().__init__(path, mode)
        self.disk = disk

    def write(self, b) -> int:
        n = min(len(b), self.disk.free)
        if n == 0 and len(b):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        written = super().write(bytes(memoryview(b)[:n]))
        self.disk.free -= written
        return written


@pytest.fixture
def disk(monkeypatch) -> Disk:
    d = Disk()
    monkeypatch.setattr("dexforce_core.recording.writer.open", d.open, raising=False)
    return d


def _eventually(fn, timeout: float = 20.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = fn()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {fn}")


def test_a_full_disk_ends_the_live_recording_and_the_server_keeps_serving(
    client_factory, data_dir: Path, disk: Disk
):
    client = client_factory(live_adapter=BoxAdapter)
    assert client.post("/api/live/reset", json={"task": "box", "seed": 1}).status_code == 200
    state = client.post("/api/live/recording/start").json()
    partial = data_dir / "box" / f"{state['recording_id']}.mcap.partial"
    start_size = partial.stat().st_size
    client.post("/api/live/play")
    _eventually(lambda: partial.stat().st_size > start_size)  # a second of frames is on disk
    disk.free = 100  # ... and then the disk is full

    state = _eventually(lambda: (s := client.get("/api/live").json())["error"] and s)
    assert "No space left on device (ENOSPC)" in state["error"]
    assert partial.name in state["error"] and "salvage" in state["error"]
    assert state["recording_id"] is None and not state["playing"]
    assert client.get("/api/health").status_code == 200  # still serving
    stop = client.post("/api/live/recording/stop", json={})
    assert stop.status_code == 422 and "not recording" in stop.json()["detail"]

    disk.free = 1 << 40  # space freed: the next recording works, and clears the error
    assert client.post("/api/live/recording/start").status_code == 200
    client.post("/api/live/step", json={"n": 10})
    done = client.post("/api/live/recording/stop", json={})
    assert done.status_code == 200 and client.get("/api/live").json()["error"] is None

    saved = salvage(partial)  # what reached the disk before it filled up is a recording
    with RecordingReader(saved, validate=True) as rec:
        assert len(rec.times) >= 10 and rec.meta.extra["salvaged"]


def test_starting_on_a_full_disk_is_refused_with_507_and_leaves_nothing(
    client_factory, data_dir: Path, disk: Disk
):
    client = client_factory(live_adapter=BoxAdapter)
    client.post("/api/live/reset", json={"task": "box", "seed": 1})
    disk.free = 0
    response = client.post("/api/live/recording/start")
    assert response.status_code == 507 and "No space left" in response.json()["detail"]
    assert not list((data_dir / "box").glob("*.partial"))
    assert client.get("/api/live").json()["recording_id"] is None


def test_a_job_output_on_a_full_disk_leaves_nothing_that_looks_finished(tmp_path, disk: Disk):
    env = TaskEnv("slide_cube")
    ep = kinesthetic_demo(env, 0)
    disk.free = 50_000  # the header fits, the frames do not
    path = tmp_path / "slide_cube" / "kin-s000.mcap"
    path.parent.mkdir()
    with pytest.raises(StorageError, match="No space left on device"):
        write_episode(ep, env, path, stage="kinesthetic", seed=0)
    assert list(path.parent.iterdir()) == []  # neither the recording nor a partial
