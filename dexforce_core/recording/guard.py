"""`read_guard`: every failure while reading a recording becomes one `RecordingError`.

Corrupt MCAP input raises many exception types (struct.error, zstd errors,
UnicodeDecodeError, KeyError, McapError, ...); callers should see one, with the path and
what was being done.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from dexforce_core.errors import RecordingError


@contextmanager
def read_guard(path: Path | str, action: str) -> Iterator[None]:
    """Re-raise any exception inside as RecordingError "<path>: cannot <action>: <why>"."""
    prefix = f"{path}: cannot {action}"
    try:
        yield
    except RecordingError as exc:
        if str(exc).startswith(str(path)):
            raise
        raise RecordingError(f"{prefix}: {exc}") from exc
    except Exception as exc:  # corrupt input raises many types; we promise exactly one
        raise RecordingError(f"{prefix}: {type(exc).__name__}: {exc}") from exc
