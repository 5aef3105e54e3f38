"""Choosing recordings by what their metadata says, never by their file names.

An uploaded or renamed replay is a replay because its metadata says so. `matches` is
the one predicate; `find` applies it to a task's files (the CLI), and the server's
`RecordingStore` applies it to its cached listing.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Literal, get_args

from dexforce_core.errors import ConfigError, RecordingError
from dexforce_core.kinds import STAGES, OutcomeLabel
from dexforce_core.recording.meta import RecordingMeta
from dexforce_core.recording.paths import task_files
from dexforce_core.recording.reader import read_meta

log = logging.getLogger(__name__)

LabelFilter = Literal[OutcomeLabel, "unlabelled"]
LABELS: tuple[LabelFilter, ...] = get_args(LabelFilter)
"""What a recording can be filtered by: an outcome, or "unlabelled" (no outcome yet)."""
UNLABELLED: LabelFilter = "unlabelled"


def label_of(meta: RecordingMeta) -> str:
    """The recording's outcome label, or "unlabelled"."""
    return meta.success or UNLABELLED


def check_filters(stage: str | None, label: str | None) -> None:
    """ConfigError naming the allowed values when `stage` or `label` is not one."""
    if stage is not None and stage not in STAGES:
        raise ConfigError(f"unknown stage {stage!r}; allowed: {', '.join(STAGES)}")
    if label is not None and label not in LABELS:
        raise ConfigError(f"unknown label {label!r}; allowed: {', '.join(LABELS)}")


def matches(meta: RecordingMeta, stage: str | None = None, label: str | None = None) -> bool:
    """Whether a recording is of `stage` and carries `label` (None: any)."""
    return (stage is None or meta.stage == stage) and (label is None or label_of(meta) == label)


def find(
    data_dir: Path | str, task: str, *, stage: str | None = None, label: str | None = None
) -> list[Path]:
    """The recordings of `task` under `data_dir` whose metadata matches, sorted by name.
    Unreadable files are skipped with a warning that names them."""
    check_filters(stage, label)
    out = []
    for path in task_files(data_dir, task):
        try:
            meta = read_meta(path)
        except RecordingError as exc:
            log.warning("skipping unreadable recording: %s", exc)
            continue
        if matches(meta, stage, label):
            out.append(path)
    return out
