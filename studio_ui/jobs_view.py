"""Following a job of the server's `JobRunner` on the page: progress bar, status, ETA.

`JobProgress` is the widget (progress bar + one status line); `watch(jobs, job_id, ...)`
follows a job in a daemon thread, calling back on every change and once at its end.
A job that fails shows its message in the status line as it is (for example
"train ... is not available in this installation" while a job kind is not built yet).
There is one ETA: the job's own (`eta_s=S` in its progress message, as training reports
it from its step rate) when it gives one, else extrapolated from its progress.
"""

from __future__ import annotations

import logging
import re
import threading
import time
from collections.abc import Callable
from typing import Literal

import viser

from dexforce_core.errors import DexForceError
from server.jobdb import JobRecord
from server.jobs import JobRunner

log = logging.getLogger(__name__)

POLL_S = 0.25
ETA_RE = re.compile(r"\s*\beta_s=(\d+(?:\.\d*)?)")
Color = Literal["green", "red", "gray", "orange"]
STATE_COLORS: dict[str, Color] = {
    "succeeded": "green",
    "failed": "red",
    "cancelled": "gray",
    "interrupted": "orange",
}


def eta_s(job: JobRecord, now: float | None = None) -> float | None:
    """Seconds left: the job's own estimate (`eta_s=` in its message), else a linear
    extrapolation of its progress since it started; None while unknown."""
    if job.state != "running":
        return None
    reported = ETA_RE.search(job.message or "")
    if reported:
        return float(reported.group(1))
    if job.started is None or job.progress < 0.02:
        return None
    elapsed = (time.time() if now is None else now) - job.started
    return max(0.0, elapsed * (1.0 - job.progress) / job.progress)


def status_text(job: JobRecord, now: float | None = None) -> str:
    """One markdown line: kind, state, percent, ETA, then the job's message (without
    its `eta_s=`, shown once as the ETA)."""
    parts = [f"**{job.kind}** {job.state}"]
    if job.state == "running":
        parts.append(f"{job.progress * 100:.0f}%")
        eta = eta_s(job, now)
        if eta is not None:
            parts.append(f"ETA {format_duration(eta)}")
    text = " · ".join(parts)
    message = ETA_RE.sub("", job.message or "")
    if message:
        text += f"  \n{'⚠ ' if job.state == 'failed' else ''}{message}"
    return text


def format_duration(seconds: float) -> str:
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    m, s = divmod(seconds, 60)
    return f"{m} min {s:02d} s" if m < 60 else f"{m // 60} h {m % 60:02d} min"


class JobProgress:
    """A progress bar and a status line, in the current GUI container."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.bar = server.gui.add_progress_bar(0.0, visible=False)
        self.status = server.gui.add_markdown("")

    def show(self, job: JobRecord) -> None:
        self.bar.visible = True
        self.bar.value = 100.0 * (1.0 if job.state == "succeeded" else job.progress)  # type: ignore[misc]
        self.bar.animated = job.state in ("queued", "running")
        self.bar.color = STATE_COLORS.get(job.state)
        self.status.content = status_text(job)

    def fail(self, message: str) -> None:
        """Show an error that happened before a job existed (e.g. invalid parameters)."""
        self.bar.visible = False
        self.status.content = f"⚠ {message}"

    def follow(
        self,
        jobs: JobRunner,
        submit: Callable[[], JobRecord],
        on_done: Callable[[JobRecord], None] | None = None,
    ) -> JobRecord | None:
        """Run `submit` (which reads the form and submits a job) and follow the job here
        until it ends, then `on_done`; a DexForceError from `submit` (a bad field, a
        refused job) is shown instead and None returned."""
        try:
            job = submit()
        except DexForceError as exc:
            self.fail(str(exc))
            return None
        self.show(job)
        watch(jobs, job.id, self.show, on_done)
        return job


def watch(
    jobs: JobRunner,
    job_id: str,
    on_update: Callable[[JobRecord], None],
    on_done: Callable[[JobRecord], None] | None = None,
) -> threading.Thread:
    """Follow `job_id` until it ends: `on_update` on each change, then `on_done`."""

    def call(fn: Callable[[JobRecord], None], job: JobRecord) -> None:
        try:
            fn(job)
        except Exception:  # e.g. the result cannot be loaded: keep following, say why
            log.exception("showing job %s failed", job_id)

    def run() -> None:
        last_version = -1
        while True:
            job = jobs.wait(job_id, timeout=POLL_S)
            if job.version != last_version or job.done:
                last_version = job.version
                call(on_update, job)
            if job.done:
                if on_done is not None:
                    call(on_done, job)
                return

    thread = threading.Thread(target=run, name=f"watch-{job_id}", daemon=True)
    thread.start()
    return thread
