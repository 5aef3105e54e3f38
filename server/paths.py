"""Names, not paths: validated ids and paths confined to the data dir.

Clients name recordings by (task, id) and policies by run name, never by path. Every
name must match `NAME_PATTERN`, so it cannot hold a separator, a dot-dot or a drive;
every path built from names is resolved (symlinks too) and must stay inside the root.
Both checks are kept on purpose: the pattern gives a clear 422, the confinement is the
guarantee.
"""

from __future__ import annotations

import re
from pathlib import Path

from dexforce_core.errors import ConfigError, NotFoundError
from dexforce_core.recording.paths import recording_file

NAME_PATTERN = r"^[A-Za-z0-9_-]{1,64}$"
_NAME_RE = re.compile(NAME_PATTERN)
POLICIES_DIR = "policies"
EXPORTS_DIR = "exports"
TMP_DIR = ".tmp"
IMPORTS_DIR = "imports"
"""Under TMP_DIR: uploaded ROS 2 bags waiting for their import job (`server.imports`)."""


def check_name(kind: str, value: object, error: type[Exception] = ConfigError) -> str:
    """`value` if it is a valid id (letters, digits, `_`, `-`; 1-64 chars), else `error`.

    Lookups pass `error=NotFoundError`: a name that cannot exist is simply not found.
    """
    if not isinstance(value, str) or not _NAME_RE.fullmatch(value):
        raise error(f"invalid {kind} {value!r}: use 1-64 letters, digits, '_' or '-' (no paths)")
    return value


def confine(root: Path, path: Path) -> Path:
    """`path` resolved; NotFoundError unless it lies inside `root` (resolved)."""
    root_r = root.resolve()
    resolved = path.resolve()
    if resolved != root_r and root_r not in resolved.parents:
        raise NotFoundError("no such file inside the data dir")
    return resolved


def recording_path(data_dir: Path, task: str, rec_id: str) -> Path:
    """`<data_dir>/<task>/<id>.mcap`, validated and confined (the file may not exist).

    Raises NotFoundError for names that are not ids (a traversal attempt finds nothing).
    """
    check_name("task", task, NotFoundError)
    check_name("recording id", rec_id, NotFoundError)
    return confine(data_dir, recording_file(data_dir, task, rec_id))


def existing_recording(data_dir: Path, task: str, rec_id: str) -> Path:
    """Like `recording_path`, but NotFoundError when there is no such recording."""
    path = recording_path(data_dir, task, rec_id)
    if not path.is_file():
        raise NotFoundError(f"no recording {task}/{rec_id}")
    return path


def policy_dir(data_dir: Path, run: str) -> Path:
    """`<data_dir>/policies/<run>`, validated and confined (it may not exist)."""
    check_name("policy run", run, NotFoundError)
    return confine(data_dir, data_dir / POLICIES_DIR / run)


def export_dir(data_dir: Path, name: str) -> Path:
    """`<data_dir>/exports/<name>`, validated and confined (it may not exist)."""
    check_name("export name", name, NotFoundError)
    return confine(data_dir, data_dir / EXPORTS_DIR / name)


def staged_import(data_dir: Path, name: str) -> Path:
    """`<data_dir>/.tmp/imports/<name>.mcap`, validated and confined (it may not exist)."""
    check_name("upload", name)
    return confine(data_dir, data_dir / TMP_DIR / IMPORTS_DIR / f"{name}.mcap")


def relative(data_dir: Path, path: Path | str) -> str | None:
    """`path` relative to the data dir as POSIX text, or None when it lies outside."""
    try:
        return Path(path).resolve().relative_to(data_dir.resolve()).as_posix()
    except (ValueError, OSError):
        return None
