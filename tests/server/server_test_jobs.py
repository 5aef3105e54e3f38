"""Job functions for the server tests; imported by name inside spawned workers."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from server.job_kinds import JobContext, JobKind


def sleepy(steps: int, dt: float, progress) -> dict:
    """Report progress `steps` times, `dt` s apart."""
    for i in range(steps):
        time.sleep(dt)
        progress((i + 1) / steps, f"step {i + 1}/{steps}")
    return {"steps": steps}


def crash(how: str, progress) -> dict:
    progress(0.5, "about to crash")
    time.sleep(0.1)
    if how == "segfault":
        os.kill(os.getpid(), signal.SIGSEGV)
    if how == "raise":
        raise ValueError("bad luck")
    os._exit(3)


def write_recording(out_dir: Path, progress) -> dict:
    """Write a real recording (what collect/replay do) and return its path."""
    from server_testlib import make_recording

    path = make_recording(Path(out_dir) / "made-by-job.mcap", n=10)
    return {"recording": path, "outside": "/etc/hostname"}


def spawn_child(pid_file: str, progress) -> dict:
    """Start a grandchild process (like the sweep's pool), record its pid, then wait."""
    import subprocess

    child = subprocess.Popen(["sleep", "1000"])
    Path(pid_file).write_text(str(child.pid))
    child.wait()
    return {}


def cpu_busy(seconds: float, progress) -> dict:
    """Burn one core for `seconds` (a stand-in for a replay in the benchmark)."""
    end = time.perf_counter() + seconds
    n = 0
    while time.perf_counter() < end:
        sum(i * i for i in range(10_000))
        n += 1
        progress(1 - (end - time.perf_counter()) / seconds, "busy")
    return {"iterations": n}


class SleepParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    steps: int = Field(5, ge=1, le=1000)
    dt: float = Field(0.02, ge=0, le=10, allow_inf_nan=False)


class CrashParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    how: str = "exit"


class NoParams(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PidParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    pid_file: str


class BusyParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    seconds: float = Field(1.0, gt=0, le=600, allow_inf_nan=False)


def _dump(p: BaseModel, ctx: JobContext) -> dict:
    return p.model_dump()


TEST_KINDS = (
    JobKind("sleep", SleepParams, "server_test_jobs:sleepy", _dump, "test: sleeps"),
    JobKind("crash", CrashParams, "server_test_jobs:crash", _dump, "test: crashes"),
    JobKind(
        "write", NoParams, "server_test_jobs:write_recording",
        lambda p, ctx: {"out_dir": ctx.data_dir / "slide_cube"}, "test: writes a recording",
    ),
    JobKind("parent", PidParams, "server_test_jobs:spawn_child", _dump, "test: has a child"),
    JobKind("busy", BusyParams, "server_test_jobs:cpu_busy", _dump, "test: burns a core"),
)  # fmt: skip
