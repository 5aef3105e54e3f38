"""POST /api/recordings/import: a real ROS 2 bag (written with rosbags) and its map,
uploaded to a real TestClient, become a recording through the `import` job."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "interop"))
from ros2_bagmaker import BagSpec, mcap_file, still_truth, write_bag  # noqa: E402

MAP = {"preset": "wonik_ros2", "fingers": {"ff": {"wrench": "/ft/ff/wrench"}}}


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> bytes:
    folder = tmp_path_factory.mktemp("bags") / "still"
    spec = BagSpec(image_topic=None, object_frame=None, duration_s=2.0)
    return mcap_file(write_bag(still_truth(), spec, folder)).read_bytes()


def _wait(client, job_id: str, timeout: float = 120) -> dict:
    deadline = time.monotonic() + timeout
    while (job := client.get(f"/api/jobs/{job_id}").json())["state"] in ("queued", "running"):
        assert time.monotonic() < deadline, job
        time.sleep(0.1)
    return job


def _staged(data_dir: Path) -> list[Path]:
    folder = data_dir / ".tmp" / "imports"
    return sorted(folder.iterdir()) if folder.is_dir() else []


def _post(client, bag: bytes, rmap: dict | str | None = MAP, **params):
    data = {} if rmap is None else {"map": rmap if isinstance(rmap, str) else json.dumps(rmap)}
    return client.post(
        "/api/recordings/import", params=params, files={"file": ("robot.mcap", bag)}, data=data
    )


def test_upload_and_import(client, data_dir: Path, bag: bytes) -> None:
    r = _post(client, bag)
    assert r.status_code == 202, r.text
    job = _wait(client, r.json()["id"])
    assert job["state"] == "succeeded", job["message"]
    (made,) = job["result"]["outputs"]["recordings"]
    assert made["task"] == "ros2"
    detail = client.get(f"/api/recordings/ros2/{made['id']}").json()
    assert detail["meta"]["extra"]["source"] == "ros2"
    assert detail["meta"]["extra"]["ros2"]["file"] == "robot.mcap"
    assert detail["meta"]["fingers"] == ["ff", "th"]
    assert _staged(data_dir) == []  # the job removed the upload
    # x_f for any k_f, like any demo: the tips press 1.5 N down after 1 s
    k_f = 0.01
    t = client.get(f"/api/recordings/ros2/{made['id']}/targets", params={"k_f": k_f}).json()
    frames = client.get(f"/api/recordings/ros2/{made['id']}/frames").json()
    x_f = np.array(frames["x_o"]) + k_f * np.array(frames["f"])
    np.testing.assert_allclose(t["targets"], x_f, atol=2e-6)
    assert np.array(frames["f"])[-1, :, 2].mean() == pytest.approx(-1.5, abs=0.05)


@pytest.mark.parametrize(
    ("rmap", "params", "match"),
    [
        ({"preset": "wonik_ros2", "tare_s": "soon"}, {}, "tare_s"),
        ("{not json", {}, "not valid JSON"),
        (None, {}, "give a map or a preset"),
        (MAP, {"task": "juggle"}, "unknown task 'juggle'"),
        (MAP, {"task": "slide_cube", "variant": "heavy"}, "unknown variant 'heavy'"),
    ],
)
def test_bad_parameters_are_refused_and_the_upload_discarded(
    client, data_dir: Path, bag: bytes, rmap, params: dict, match: str
) -> None:
    r = _post(client, bag, rmap, **params)
    assert r.status_code == 422, r.text
    assert match in r.text
    assert _staged(data_dir) == []
    assert client.get("/api/jobs", params={"kind": "import"}).json() == []


def test_a_file_that_is_not_a_bag_fails_the_job_and_leaves_nothing(client, data_dir) -> None:
    r = _post(client, b"just some bytes" * 100)
    assert r.status_code == 202
    job = _wait(client, r.json()["id"])
    assert job["state"] == "failed" and "is not a ROS 2 bag" in job["message"]
    assert _staged(data_dir) == [] and not (data_dir / "ros2").exists()


def test_replay_and_sweep_of_an_import_without_task_are_refused(client, bag: bytes) -> None:
    r = _post(client, bag, None, preset="wonik_ros2")  # a preset alone, in the query
    assert r.status_code == 202, r.text
    job = _wait(client, r.json()["id"])
    (made,) = job["result"]["outputs"]["recordings"]
    ref = {"task": made["task"], "id": made["id"]}
    for kind in ("replay", "sweep"):
        r = client.post("/api/jobs", json={"kind": kind, "params": {"recording": ref}})
        assert r.status_code == 422, r.text
        assert "imported from ROS 2 without --task" in r.text and "--task NAME" in r.text
