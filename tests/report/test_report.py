import pytest
from PIL import Image

from dexforce_core.errors import ConfigError
from dexforce_core.report import (
    Counts,
    compare_to_baseline,
    fisher_success,
    kf_ranges,
    outcome_bars,
)


def test_fisher_matches_known_table():
    # 27/30 vs 2/30: overwhelmingly significant; 10/30 vs 12/30 is not
    strong = fisher_success(Counts(27, 1, 2), Counts(2, 3, 25))
    assert strong["significant"] and strong["p_value"] < 1e-9
    weak = fisher_success(Counts(10, 5, 15), Counts(12, 2, 16))
    assert not weak["significant"] and 0.5 < weak["p_value"] <= 1.0
    assert fisher_success(Counts(5, 0, 5), Counts(5, 0, 5))["p_value"] == pytest.approx(1.0)


def test_compare_to_baseline_and_errors():
    res = {"rgb": Counts(3, 0, 27), "rgb_ft": Counts(20, 0, 10), "rgb_contact": Counts(4, 0, 26)}
    out = compare_to_baseline(res, "rgb")
    assert set(out) == {"rgb_ft", "rgb_contact"} and out["rgb_ft"]["significant"]
    with pytest.raises(ConfigError, match="baseline"):
        compare_to_baseline(res, "state")
    with pytest.raises(ConfigError):
        Counts(-1, 0, 0)


def test_plots_are_pngs(tmp_path):
    p = outcome_bars(
        {"x_f": Counts(25, 2, 3), "x_o": Counts(0, 1, 29)},
        tmp_path / "bars.png",
        stars={"x_f": True},
    )
    k = kf_ranges(
        {
            "slide_cube": {
                "kf_min_mean": 0.0033,
                "kf_max_mean": 0.014,
                "kf_min_std": 0.0005,
                "kf_max_std": 0.001,
            }
        },
        tmp_path / "kf.png",
    )
    for path in (p, k):
        img = Image.open(path)
        assert img.format == "PNG" and img.size[0] > 300


def test_report_command_compares_runs(tmp_path):
    import json
    import subprocess
    import sys

    for name, counts in (("ft", (24, 3, 3)), ("rgb", (8, 4, 18))):
        (tmp_path / name).mkdir()
        s, p, f = counts
        (tmp_path / name / "eval-default.json").write_text(
            json.dumps({"success": s, "partial": p, "failure": f})
        )
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "dexforce_core.cli",
            "report",
            str(tmp_path / "ft"),
            str(tmp_path / "rgb"),
            "--baseline",
            "rgb",
            "--out",
            str(tmp_path / "r.png"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["rates"]["ft"] == 0.8 and result["fisher"]["ft"]["significant"]
    assert (tmp_path / "r.png").stat().st_size > 1000
    missing = subprocess.run(
        [sys.executable, "-m", "dexforce_core.cli", "report", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert missing.returncode == 2 and "dexforce evaluate" in missing.stderr
