"""A replay's force fidelity in the REST recording detail: stored, measured, unavailable."""

from __future__ import annotations

import pytest
from server_testlib import make_recording


def test_replay_detail_measures_fidelity_against_its_source(client, data_dir, recording):
    make_recording(
        data_dir / "slide_cube" / "rep-1.mcap", stage="replay", force_n=1.5, source_id="demo-1"
    )
    fid = client.get("/api/recordings/slide_cube/rep-1").json()["fidelity"]
    assert fid["available"] and fid["n_frames"] == 90
    ff = fid["fingers"]["ff"]  # 1.5 N where the demo pressed 1 N, all the way
    assert ff["rms_error_n"] == pytest.approx(0.5) and ff["rel_error"] == pytest.approx(0.5)
    assert ff["contact_iou"] == 1.0 and ff["peak_ratio"] == pytest.approx(1.5)
    assert fid["overall"] == ff
    assert client.get("/api/recordings/slide_cube/demo-1").json()["fidelity"] is None


@pytest.mark.parametrize(
    ("source", "why"),
    [("gone", "slide_cube/gone cannot be read"), ("../etc", "cannot be read"), (None, "no source")],
)
def test_a_replay_without_a_reachable_demo_reports_fidelity_unavailable(
    client, data_dir, source, why
):
    make_recording(data_dir / "slide_cube" / "rep-2.mcap", stage="replay", source_id=source)
    r = client.get("/api/recordings/slide_cube/rep-2")
    assert r.status_code == 200
    fid = r.json()["fidelity"]
    assert fid["available"] is False and why in fid["reason"]
    assert client.get("/api/recordings/slide_cube/rep-2/frames").status_code == 200
