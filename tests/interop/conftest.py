"""Fixtures of the ROS 2 tests: one simulated demo (the ground truth) per session, and
bags written from it with rosbags (`ros2_bagmaker`), cached per spec."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from ros2_bagmaker import BagSpec, Truth, simulate, write_bag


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


@pytest.fixture
def data_dir(tmp_path: Path) -> Path:
    d = tmp_path / "data"
    d.mkdir()
    return d
