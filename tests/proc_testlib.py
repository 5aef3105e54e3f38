"""Process checks shared by the tests (a unique module name: tests/ has no __init__.py)."""

from __future__ import annotations

import os
from pathlib import Path


def alive(pid: int) -> bool:
    """Whether process `pid` still runs: it exists and is not a zombie (dead, but not yet
    reaped by its killed parent's reaper)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(") ")[-1]
    except FileNotFoundError:  # gone since the signal check
        return False
    return not state.startswith("Z")
