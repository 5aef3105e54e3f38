"""Importing an uploaded ROS 2 bag: stage the file, then hand it to an `import` job.

`staged_import(data_dir)` gives a file under `<data_dir>/.tmp/imports/` to stream the
upload into (the REST route) or to write it to (the studio's Import control); `submit`
queues the `import` job, which reads the file and deletes it when it ends, however it
ends. A file whose job was never queued (the block raised, the parameters were refused)
is deleted when the block ends; one left by a killed server goes with `.tmp` at the next
start (`RecordingStore.recover`). Both faces call these two, so a POST and a button do
the same thing.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from server.jobdb import JobRecord
from server.jobs import JobRunner
from server.paths import staged_import as staged_path


@dataclass
class StagedImport:
    """An uploaded bag waiting for its job: `name` (the job's `upload`), `path`, `file`."""

    name: str
    path: Path
    file: BinaryIO
    kept: bool = field(default=False)

    def submit(self, jobs: JobRunner, filename: str | None, **options: Any) -> JobRecord:
        """Queue the `import` job of this file (ConfigError with the reasons if refused).

        `options`: map (dict), preset, task, variant, stage, source_id, as the job's
        parameters (`server.job_kinds.ImportParams`)."""
        self.file.flush()
        params = {"upload": self.name, "filename": filename, **options}
        job = jobs.submit("import", {k: v for k, v in params.items() if v is not None})
        self.kept = True  # the job owns the file now
        return job


@contextmanager
def staged_import(data_dir: Path) -> Iterator[StagedImport]:
    """A new staged file; deleted at the end of the block unless a job took it."""
    name = f"import-{uuid.uuid4().hex[:16]}"
    path = staged_path(data_dir, name)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "xb") as fh:
        staged = StagedImport(name, path, fh)
        try:
            yield staged
        finally:
            if not staged.kept:
                path.unlink(missing_ok=True)
