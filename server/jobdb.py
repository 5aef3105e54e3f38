"""`JobDB`: job records persisted in SQLite (`<data_dir>/studio.sqlite`).

One table, `jobs`; params and result are JSON text, times are Unix seconds. The
connection is shared by the runner's threads behind one lock (SQLite serialises
writers anyway, and a job table is tiny).
"""

from __future__ import annotations

import json
import sqlite3
import threading
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, get_args

DB_NAME = "studio.sqlite"
"""The job database's file name inside the data dir."""
JobState = Literal["queued", "running", "succeeded", "failed", "cancelled", "interrupted"]
STATES: tuple[JobState, ...] = get_args(JobState)
ACTIVE_STATES: tuple[JobState, ...] = ("queued", "running")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    params TEXT NOT NULL,
    state TEXT NOT NULL,
    progress REAL NOT NULL DEFAULT 0,
    message TEXT NOT NULL DEFAULT '',
    result TEXT,
    created REAL NOT NULL,
    started REAL,
    finished REAL
);
CREATE INDEX IF NOT EXISTS jobs_created ON jobs (created);
"""
_COLUMNS = (
    "id",
    "kind",
    "params",
    "state",
    "progress",
    "message",
    "result",
    "created",
    "started",
    "finished",
)


@dataclass(frozen=True)
class JobRecord:
    """One job as stored; `progress` is 0-1, times are Unix seconds (None until reached)."""

    id: str
    kind: str
    params: dict[str, Any]
    state: JobState
    created: float
    progress: float = 0.0
    message: str = ""
    result: dict[str, Any] | None = None
    started: float | None = None
    finished: float | None = None
    version: int = field(default=0, compare=False)  # bumped on every in-memory change

    @property
    def done(self) -> bool:
        return self.state not in ACTIVE_STATES

    def evolve(self, **changes: Any) -> JobRecord:
        return replace(self, version=self.version + 1, **changes)


class JobDB:
    """The `jobs` table of one SQLite file."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._conn = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        with self._lock:
            self._conn.execute("PRAGMA journal_mode=WAL")
            self._conn.executescript(_SCHEMA)

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    def put(self, job: JobRecord) -> None:
        """Insert or replace `job`."""
        row = (
            job.id,
            job.kind,
            json.dumps(job.params, allow_nan=False),
            job.state,
            job.progress,
            job.message,
            None if job.result is None else json.dumps(job.result, allow_nan=False),
            job.created,
            job.started,
            job.finished,
        )
        marks = ", ".join("?" * len(_COLUMNS))
        with self._lock:
            self._conn.execute(
                f"INSERT OR REPLACE INTO jobs ({', '.join(_COLUMNS)}) VALUES ({marks})", row
            )

    def get(self, job_id: str) -> JobRecord | None:
        with self._lock:
            row = self._conn.execute(
                f"SELECT {', '.join(_COLUMNS)} FROM jobs WHERE id = ?", (job_id,)
            ).fetchone()
        return None if row is None else _record(row)

    def list(
        self, state: str | None = None, kind: str | None = None, limit: int = 100
    ) -> list[JobRecord]:
        """Newest first, optionally filtered by state and kind."""
        where, args = [], []
        for column, value in (("state", state), ("kind", kind)):
            if value is not None:
                where.append(f"{column} = ?")
                args.append(value)
        sql = f"SELECT {', '.join(_COLUMNS)} FROM jobs"
        if where:
            sql += " WHERE " + " AND ".join(where)
        sql += " ORDER BY created DESC, id DESC LIMIT ?"
        with self._lock:
            rows = self._conn.execute(sql, (*args, limit)).fetchall()
        return [_record(r) for r in rows]

    def interrupt_active(self, now: float, message: str) -> int:
        """Mark every queued/running job `interrupted`; return how many were."""
        with self._lock:
            cur = self._conn.execute(
                "UPDATE jobs SET state = 'interrupted', message = ?, finished = ? "
                "WHERE state IN ('queued', 'running')",
                (message, now),
            )
        return cur.rowcount


def _record(row: tuple) -> JobRecord:
    data = dict(zip(_COLUMNS, row, strict=True))
    data["params"] = json.loads(data["params"])
    data["result"] = None if data["result"] is None else json.loads(data["result"])
    return JobRecord(**data)
