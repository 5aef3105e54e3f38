"""Shared fixtures. Tests use the real Allegro model (MENAGERIE_ROOT, else ../shared/menagerie)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("DEXFORCE_SHARED", REPO.parent / "shared"))

if "MENAGERIE_ROOT" not in os.environ and (SHARED / "menagerie").is_dir():
    os.environ["MENAGERIE_ROOT"] = str(SHARED / "menagerie")
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    return SHARED
