"""The public API: exported names resolve; ids from paths."""

from __future__ import annotations

import math

import pytest

import dexforce_core.recording as recording
from dexforce_core.bench.recording import run
from dexforce_core.errors import ConfigError
from dexforce_core.recording import STAGES, recording_id_from_path


def test_every_exported_name_resolves():
    for name in recording.__all__:
        assert getattr(recording, name) is not None, name
    assert STAGES == ("kinesthetic", "replay", "rollout")


def test_recording_id_from_path():
    assert recording_id_from_path("recordings/flip_box/2025-demo-3.mcap") == "2025-demo-3"
    assert recording_id_from_path("x/a.b.mcap.partial") == "a.b"
    for bad in ("a.json", ".mcap", "a.mcap.tmp"):
        with pytest.raises(ConfigError):
            recording_id_from_path(bad)


def test_benchmark_runs_and_reports_every_number():
    result = run(minutes=0.05)
    for key in (
        "write_frames_per_s",
        "overhead_fraction_of_30hz_budget",
        "load_all_arrays_ms",
        "seek_p95_ms",
        "salvage_half_s",
        "image_at_p95_ms",
    ):
        assert math.isfinite(result[key]) and result[key] > 0, key
    assert result["frames"] == 90 and 0 < result["salvage_half_frames"] < 90
