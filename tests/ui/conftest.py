"""Fixtures for the studio tests: real demos in a session data dir, a started studio.

The studio runs on `ViserServer(port=0)` with the origin guard, over real services
(RecordingStore, JobRunner with local worker processes, LiveSession with the task
adapter); `ViserProbe` drives it over a real websocket like a browser.
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from ui_testlib import DEMO, TASK
from viser_probe import ViserProbe

from dexforce_core.pipeline import kinesthetic_demo, write_episode
from dexforce_core.tasks import TaskEnv
from server.job_kinds import JobKinds
from studio_ui import Studio
from studio_ui.app import standalone_studio


@pytest.fixture(scope="session")
def demo_dir(tmp_path_factory) -> Path:
    """A data dir holding one scripted slide_cube demo (seed 0), made once per session."""
    root = tmp_path_factory.mktemp("studio-data")
    env = TaskEnv(TASK)
    path = root / TASK / f"{DEMO}.mcap"
    path.parent.mkdir(parents=True)
    write_episode(kinesthetic_demo(env, 0), env, path, stage="kinesthetic", seed=0)
    return root


@pytest.fixture
def data_dir(demo_dir: Path, tmp_path: Path) -> Path:
    """A fresh copy of the session's data dir (tests may annotate or add recordings)."""
    out = tmp_path / "data"
    shutil.copytree(demo_dir, out)
    return out


@pytest.fixture
def studio_factory(data_dir: Path) -> Iterator[Callable[..., Studio]]:
    """Make started studios; `kinds` replaces the job kinds (default: the built-in ones)."""
    with contextlib.ExitStack() as stack:

        def make(kinds: JobKinds | None = None) -> Studio:
            return stack.enter_context(standalone_studio(data_dir, kinds=kinds, max_workers=2))

        yield make


@pytest.fixture
def studio(studio_factory) -> Studio:
    return studio_factory()


@pytest.fixture
def probe(studio: Studio) -> Iterator[ViserProbe]:
    with ViserProbe(f"ws://127.0.0.1:{studio.server.get_port()}") as p:
        yield p
