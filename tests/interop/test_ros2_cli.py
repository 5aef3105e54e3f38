"""`dexforce import` and `dexforce targets` as a user runs them (real processes)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from test_ros2_targets import read_mcap


def _dexforce(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "studio_ui.cli", *args], capture_output=True, text=True, timeout=180
    )


def test_import_then_targets(short_mcap: Path, tmp_path: Path) -> None:
    data = tmp_path / "data"
    run = _dexforce("import", str(short_mcap), "--preset", "wonik_ros2", "--data-dir", str(data))
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout.strip().splitlines()[-1])
    assert result["task"] == "ros2" and result["fingers"] == ["ff", "th"]
    rec = data / "ros2" / f"{result['id']}.mcap"
    out = tmp_path / "t.mcap"
    run = _dexforce("targets", str(rec), "--k-f", "0.005", "--out", str(out),
                    "--topic-prefix", "/hand/x_f")  # fmt: skip
    assert run.returncode == 0, run.stderr
    info = json.loads(run.stdout.strip().splitlines()[-1])
    assert info["topics"] == ["/hand/x_f/ff", "/hand/x_f/th"] and info["k_f"] == 0.005
    assert sorted(read_mcap(out)) == info["topics"]


def test_import_needs_a_map_or_a_preset(short_mcap: Path, tmp_path: Path) -> None:
    run = _dexforce("import", str(short_mcap), "--data-dir", str(tmp_path))
    assert run.returncode == 2
    assert "give --map MAP.json or --preset (wonik_ros2, simlab_v4)" in run.stderr
    assert list(tmp_path.iterdir()) == []
