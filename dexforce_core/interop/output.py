"""An export folder that appears whole or not at all.

`staged_folder(out)` yields a hidden temporary folder beside `out` (same parent, so the
final rename is atomic); the export writes into it; on success it is renamed to `out`,
on any failure (an error, a full disk, Ctrl-C) it is deleted. An existing `out` is
refused unless `overwrite`; then the old folder is moved aside only once the new one is
complete, and deleted after the new one is in place: a failed export leaves the old one
untouched. A process killed mid-export leaves only the hidden `.<name>.<pid>.tmp`.
"""

from __future__ import annotations

import logging
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from dexforce_core.errors import ConfigError
from dexforce_core.recording.paths import fsync_dir

log = logging.getLogger(__name__)


def check_out(out: Path, overwrite: bool) -> Path:
    """`out` if it may be written (ConfigError if it exists and `overwrite` is off)."""
    out = Path(out)
    if out.exists() or out.is_symlink():
        if not overwrite:
            raise ConfigError(f"{out} exists; pass overwrite (--overwrite) to replace it")
        if not out.is_dir() or out.is_symlink():
            raise ConfigError(f"{out} exists and is not a folder; refusing to replace it")
    return out


@contextmanager
def staged_folder(out: Path | str, *, overwrite: bool = False) -> Iterator[Path]:
    """Yield the temporary folder to write `out` into; publish it when the block ends."""
    out = check_out(Path(out), overwrite)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)  # this process's own leftover, if any
    tmp.mkdir()
    try:
        yield tmp
        _publish(tmp, check_out(out, overwrite))
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _publish(tmp: Path, out: Path) -> None:
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.{os.getpid()}.old")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(out, old)
    try:
        os.replace(tmp, out)
    except BaseException:
        if old is not None:
            os.replace(old, out)  # put the previous export back
        raise
    fsync_dir(out.parent)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    log.info("wrote %s", out)
