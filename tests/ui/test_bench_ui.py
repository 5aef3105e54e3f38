"""The UI benchmark stays runnable (it builds the same stack as the tests)."""

import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_ui.py"


def test_bench_ui_prints_its_figures():
    out = subprocess.run([sys.executable, str(BENCH), "0.2"], capture_output=True, text=True,
                         timeout=240)  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["frames"] == 360 and result["scrub_ms"]["n"] == 200
    assert set(result["bars"]) == {"scrub_p95_le_30ms", "playback_ge_30_per_s", "live_ge_30_per_s"}
