import json
import subprocess
import sys


def test_bench_sim_prints_json_last_line():
    out = subprocess.run(
        [sys.executable, "-m", "dexforce_core.cli", "bench", "sim", "--quick"],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["raw_step_hz"] > 0 and result["impedance_step_hz"] > 0
    assert 0 < result["ratio"] < 2


def test_public_names_resolve():
    import dexforce_core.control as control
    import dexforce_core.hand as hand

    for module in (hand, control):
        for name in module.__all__:
            assert getattr(module, name) is not None
