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


@pytest.fixture(scope="session")
def ray_cluster():
    """One local Ray cluster for the whole session (2 CPUs, loopback only, token auth, no
    dashboard: `dexforce_core.raycluster`); starting one costs ~5 s and ~0.9 GB.

    Ray workers import test helpers by name, so their folders go on PYTHONPATH first.
    """
    from dexforce_core import raycluster

    helpers = [str(REPO / "tests" / d) for d in ("core", "server")]
    os.environ["PYTHONPATH"] = os.pathsep.join([*helpers, os.environ.get("PYTHONPATH", "")])
    raycluster.connect(num_cpus=2, log_to_driver=False)
    yield raycluster
    raycluster.shutdown()
