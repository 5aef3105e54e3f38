"""The export job: POST /api/jobs {"kind": "export"} writes a dataset under exports/."""

from __future__ import annotations

import json
import re

import pytest
import zarr
from server_testlib import make_recording
from test_api_jobs import _wait

TASK = "slide_cube"


@pytest.fixture
def replays(data_dir):
    for i in range(3):
        make_recording(
            data_dir / TASK / f"rep-{i}.mcap", stage="replay", success="failure" if i else "success"
        )
    make_recording(data_dir / "flip_box" / "other.mcap", task="flip_box", stage="replay")
    return data_dir


def _submit(client, **params):
    return client.post("/api/jobs", json={"kind": "export", "params": params})


def test_a_task_filter_exports_lerobot_under_exports(client, replays):
    params = {"format": "lerobot", "task": TASK, "label": "failure", "action": "observed"}
    r = _submit(client, **params, images=False, fps=10, name="fails")
    assert r.status_code == 202, r.text
    job = _wait(client, r.json()["id"], timeout=120)
    assert job["state"] == "succeeded", job["message"]
    assert job["progress"] == 1.0 and job["result"]["episodes"] == 2
    assert (
        job["result"]["out"] == "exports/fails"
        and "exports/fails" in job["result"]["outputs"]["files"]
    )
    info = json.loads((replays / "exports/fails/meta/info.json").read_text())
    assert info["total_episodes"] == 2 and info["fps"] == 10
    again = _submit(client, **params, images=False, name="fails")
    assert again.status_code == 422 and "exists" in again.json()["detail"]
    assert len(client.get("/api/recordings").json()) == 4  # an export is not a recording


def test_named_recordings_export_zarr(client, replays):
    refs = [{"task": TASK, "id": "rep-2"}, {"task": TASK, "id": "rep-0"}]
    r = _submit(client, format="zarr", recordings=refs, action="observed", images=False, name="two")
    job = _wait(client, r.json()["id"], timeout=120)
    assert job["state"] == "succeeded", job["message"]
    assert job["result"]["out"] == "exports/two.zarr"
    root = zarr.open_group(str(replays / "exports/two.zarr"), mode="r")
    assert root.attrs["recordings"] == ["rep-2", "rep-0"]


def test_images_asked_of_recordings_without_them_fail_the_job_by_name(client, replays):
    r = _submit(client, format="lerobot", task=TASK, action="observed", name="imgs")
    job = _wait(client, r.json()["id"], timeout=120)
    assert job["state"] == "failed" and "without a wrist image" in job["message"]
    assert "rep-0" in job["message"] and not (replays / "exports/imgs").exists()


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"format": "lerobot"}, "name the recordings, or a task"),
        ({"format": "parquet", "task": TASK}, "format"),
        ({"format": "zarr", "task": TASK, "fps": 0}, "fps"),
        ({"format": "zarr", "task": TASK, "fps": 7}, "fps=7 does not divide 30 Hz"),
        ({"format": "zarr", "task": TASK, "name": "../up"}, "name"),
        ({"format": "zarr", "task": TASK, "stage": "rollout"}, "no recordings of task"),
        ({"format": "zarr", "recordings": []}, "recordings"),
        (
            {
                "format": "zarr",
                "recordings": [{"task": TASK, "id": "rep-0"}, {"task": "flip_box", "id": "other"}],
            },
            "mixed tasks.*slide_cube: rep-0; flip_box: other",
        ),
        ({"format": "zarr", "recordings": [{"task": TASK, "id": "nope"}]}, "no recording"),
    ],
)
def test_bad_export_parameters_get_422(client, replays, params, match):
    r = _submit(client, **params)
    assert r.status_code == 422, r.text
    assert re.search(match, json.dumps(r.json()["detail"])), r.text
    assert client.get("/api/jobs").json() == []
