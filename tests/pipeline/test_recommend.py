"""`recommend` on real slide_cube demos, its cache, and `dexforce recommend`."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from PIL import Image

from dexforce_core.errors import ConfigError
from dexforce_core.pipeline import collect, recommend, replay
from dexforce_core.pipeline import recommend_cache as cache
from dexforce_core.pipeline.recommend import pick_demos
from dexforce_core.pipeline.sweep import K_F_CAP, grid
from dexforce_core.recording import annotate
from dexforce_core.report import force_error_curves

STEP = 0.004  # coarse: 0.0005 below the default, 0.0085, 0.0125, ... above it


@pytest.fixture(scope="module")
def two_demos(tmp_path_factory):
    data = tmp_path_factory.mktemp("data")
    made = collect("slide_cube", 2, 0, data)
    assert made["succeeded"] == 2
    return data, made["recordings"]


@pytest.fixture(scope="module")
def first(two_demos):
    data, _ = two_demos
    return recommend("slide_cube", data, n=2, step=STEP, workers=2)


def test_recommendation_lies_in_both_demos_ranges_and_replays_there(first, two_demos, tmp_path):
    data, paths = two_demos
    assert not first["cached"] and first["n_demos"] == 2 and first["excluded"] == []
    lo, hi = first["intersection"]
    best = first["recommended"]
    assert 0 < lo <= 0.0045 <= hi and lo <= best <= hi
    assert first["centre"] == pytest.approx((lo + hi) / 2)
    for row in first["per_demo"]:
        assert row["k_min"] <= lo and hi <= row["k_max"]
    # Measured again, independently: each demo replayed at the recommendation succeeds,
    # and the median fidelity reported there is theirs (replays are deterministic).
    errors = []
    for path in paths:
        result = replay(path, tmp_path, k_f=best)
        assert result["outcome"] == "success"
        errors.append(result["fidelity"]["overall"]["rel_error"])
    reported = first["fidelity_at_recommended"]
    assert reported["n"] == 2
    assert reported["rel_error"] == pytest.approx(sum(errors) / 2, abs=1e-5)
    curve = {row[0]: row for row in first["curve"]}
    assert min(curve[k][1] for k in curve if lo <= k <= hi) == curve[best][1]
    png = force_error_curves({"slide_cube": first, "again": first}, tmp_path / "err.png")
    assert Image.open(png).format == "PNG"


def test_a_rerun_with_the_same_demos_is_served_from_the_cache(first, two_demos):
    data, paths = two_demos
    annotate(paths[0], notes="relabelled, same forces")  # rewrites the file, not the forces
    again = recommend("slide_cube", data, n=2, step=STEP, workers=2)
    assert again["cached"]
    assert {k: v for k, v in again.items() if k != "cached"} == {
        k: v for k, v in first.items() if k != "cached"
    }
    entry = cache.latest(data, "slide_cube", "default")
    assert (
        entry["demos"]
        == first["demos"]
        == [p.stem for p in pick_demos(data, "slide_cube", "default", 2)]
    )
    # The command line reads the same cache and prints the same recommendation.
    out = subprocess.run(
        [sys.executable, "-m", "dexforce_core.cli", "recommend", "slide_cube", "--n", "2",
         "--step", str(STEP), "--data-dir", str(data)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    printed = json.loads(out.stdout.strip().splitlines()[-1])
    assert printed["cached"] and printed["recommended"] == first["recommended"]
    assert "ranges' intersection" in out.stderr


def test_no_demos_and_bad_arguments_say_what_to_do(tmp_path):
    with pytest.raises(ConfigError, match="dexforce collect slide_cube"):
        recommend("slide_cube", tmp_path, n=2)
    with pytest.raises(ConfigError, match="variant"):
        recommend("slide_cube", tmp_path, variant="heavy")
    with pytest.raises(ConfigError, match="step"):
        recommend("slide_cube", tmp_path, step=float("nan"))
    with pytest.raises(ConfigError, match="n="):
        recommend("slide_cube", tmp_path, n=0)


def test_cache_survives_a_corrupt_file_and_keys_on_the_demos(tmp_path):
    path = cache.cache_file(tmp_path, "slide_cube")
    path.parent.mkdir()
    path.write_text("{not json")
    key = {"version": cache.CACHE_VERSION, "variant": "default", "demos": [["a", "0"]]}
    assert cache.lookup(tmp_path, "slide_cube", key) is None  # unreadable: empty
    cache.store(tmp_path, "slide_cube", key, {"recommended": 0.004})
    other = {**key, "demos": [["a", "1"]]}  # the same id with other forces
    assert cache.lookup(tmp_path, "slide_cube", key) == {"recommended": 0.004}
    assert cache.lookup(tmp_path, "slide_cube", other) is None
    assert [p.name for p in path.parent.iterdir()] == [cache.CACHE_NAME]  # no temp left


@pytest.mark.parametrize("step", [0.0001, 0.0005, 0.0007, 0.003, 0.005])
def test_sweep_grids_stay_within_zero_and_the_cap(step):
    down, up = grid(-1, step), grid(1, step)
    assert all(k >= 0 for k in down) and all(k <= K_F_CAP for k in up)
    assert len(down) == int(0.0045 / step + 1e-9) and len(up) == int(0.0205 / step + 1e-9)
