"""`dexforce bench export --quick`: every format runs and the figures add up."""

from __future__ import annotations

from dexforce_core.bench.export import RUNS, run


def test_bench_export_quick_reports_every_format():
    result = run(quick=True)
    assert result["episodes"] == 3 and result["mcap_mb"] > 0 and len(result["loadavg"]) == 3
    for name in RUNS:
        figures = result[name]
        assert figures["frames"] == (30 if name.endswith("10fps") else 90)
        assert figures["frames_per_s"] > 0 and figures["out_mb"] > 0
        assert figures["out_vs_mcap"] == figures["out_mb"] / result["mcap_mb"]
