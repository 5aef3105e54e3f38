"""Fixtures of the ROS 2 tests: one simulated demo (the ground truth) per session, and
bags written from it with rosbags (`ros2_bagmaker`), cached per spec."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from ros2_bagmaker import BagSpec, Truth, mcap_file, simulate, write_bag

from dexforce_core.interop.ros2_import import import_bag


@pytest.fixture(scope="session")
def truth() -> Truth:
    """grasp_battery, seed 0: index and thumb both press (4.5 s)."""
    return simulate("grasp_battery", 0)


@pytest.fixture(scope="session")
def make_bag(truth: Truth, tmp_path_factory) -> Callable[..., Path]:
    """`make_bag(name, **spec fields)` -> a rosbag2 folder (written once per name)."""
    made: dict[str, Path] = {}
    root = tmp_path_factory.mktemp("bags")

    def make(name: str, **spec) -> Path:
        if name not in made:
            made[name] = write_bag(truth, BagSpec(**spec), root / name)
        return made[name]

    return make


@pytest.fixture(scope="session")
def short_mcap(make_bag) -> Path:
    """A 1.5 s bag (Wonik names, no camera) as an MCAP file."""
    return mcap_file(make_bag("short", duration_s=1.5, image_topic=None))


@pytest.fixture(scope="session")
def studio_recording(short_mcap: Path, tmp_path_factory) -> Path:
    """A recording imported from `short_mcap` (preset wonik_ros2, no task)."""
    out = tmp_path_factory.mktemp("imported")
    return Path(import_bag(short_mcap, out, preset="wonik_ros2")["recording"])


@pytest.fixture
def data_dir(tmp_path: Path) -> Path:
    d = tmp_path / "data"
    d.mkdir()
    return d
