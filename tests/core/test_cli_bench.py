import json
import subprocess
import sys

import pytest


def _bench_quick(name: str, timeout: float) -> dict:
    """Run `dexforce bench NAME --quick` in a process; the JSON on its last line."""
    out = subprocess.run(
        [sys.executable, "-m", "dexforce_core.cli", "bench", name, "--quick"],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_bench_sim_prints_json_last_line():
    result = _bench_quick("sim", timeout=120)
    assert result["raw_step_hz"] > 0 and result["impedance_step_hz"] > 0
    # The ratio is of the two rates it reports (how fast each ran is the benchmark's, not
    # a test's: on a loaded machine either may be slowed).
    assert result["ratio"] == pytest.approx(
        result["impedance_step_hz"] / result["raw_step_hz"], abs=2e-3
    )


def test_public_names_resolve():
    import importlib

    names = ("hand", "control", "recording", "tasks", "pipeline", "learn", "report", "interop")
    modules = [importlib.import_module(f"dexforce_core.{n}") for n in names]
    modules.append(importlib.import_module("studio_ui"))
    for module in modules:
        for name in module.__all__:
            assert getattr(module, name) is not None


def test_console_entry_lists_every_command():
    out = subprocess.run(
        [sys.executable, "-c", "import studio_ui.cli as c; c.main(['--help'])"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    for command in (
        "tasks",
        "collect",
        "replay",
        "sweep",
        "train",
        "evaluate",
        "report",
        "bench",
        "import",
        "targets",
        "serve",
        "studio",
    ):
        assert command in out.stdout


def test_bench_recording_quick_prints_json():
    result = _bench_quick("recording", timeout=300)
    assert result["frames"] == 900 and result["seek_p95_ms"] > 0


def test_bench_tasks_runs_a_variant_only_where_a_task_has_it():
    import pytest

    from dexforce_core.bench.tasks import run
    from dexforce_core.errors import ConfigError

    with pytest.raises(ConfigError, match="variant 'ood'"):
        run(quick=True, tasks=["slide_cube"], variant="ood")
    rows = run(quick=True, tasks=["slide_cube", "unscrew_nut"], n=1, variant="ood")
    assert list(rows) == ["unscrew_nut/ood"]
    assert rows["unscrew_nut/ood"]["n"] == 1 and 0 <= rows["unscrew_nut/ood"]["demo_success"] <= 1


def test_bench_ros2_quick_prints_json():
    result = _bench_quick("ros2", timeout=300)
    assert result["bag_s"] == 4.0 and result["frames"] >= 4 * 30 - 2
    assert result["images"] >= result["frames"] - 1
    assert result["bag_s_per_cpu_s"] > 0 and result["peak_rss_mib"] > 50


def test_bench_scale_quick_gets_one_answer_on_every_pool():
    """`dexforce bench scale --quick`: its own local Ray and torchrun, about 80 s here."""
    result = _bench_quick("scale", timeout=480)
    sweeps, evals = result["sweep"], result["evaluate"]
    assert set(sweeps) == set(evals) == {"local x1", "local x2", "ray x1", "ray x2"}
    # Where the episodes ran changes how long they took, never what they gave.
    assert len({tuple(row["k_range"]) for row in sweeps.values()}) == 1
    assert len({row["trials"] for row in sweeps.values()}) == 1
    assert len({tuple(row["outcomes"]) for row in evals.values()}) == 1
    assert sum(evals["local x1"]["outcomes"]) == 4
    for kind in ("sweep", "evaluate"):
        for backend in ("local", "ray"):
            assert result["speedup"][kind][backend]["speedup"] > 0
    assert result["ray_task_overhead_ms"]["round_trip"] > 0
    assert result["train"]["nproc 2 x1 threads"]["samples_per_s"] > 0
