"""The jobs API: typed parameters, the real pipeline jobs, progress events, cancel."""

from __future__ import annotations

import json
import time

import pytest


def _wait(client, job_id: str, timeout: float = 60) -> dict:
    deadline = time.monotonic() + timeout
    while (job := client.get(f"/api/jobs/{job_id}").json())["state"] in ("queued", "running"):
        assert time.monotonic() < deadline, job
        time.sleep(0.05)
    return job


def _events(client, job_id: str) -> list[tuple[str, dict]]:
    out, event = [], None
    with client.stream("GET", f"/api/jobs/{job_id}/events") as r:
        assert r.headers["content-type"].startswith("text/event-stream")
        for line in r.iter_lines():
            if line.startswith("event: "):
                event = line[7:]
            elif line.startswith("data: "):
                out.append((event, json.loads(line[6:])))
    return out


def test_collect_then_replay_through_the_api(client) -> None:
    """The real Stage-1 and Stage-2 functions run as jobs and link their recordings."""
    r = client.post(
        "/api/jobs", json={"kind": "collect", "params": {"task": "slide_cube", "n": 1, "seed": 3}}
    )
    assert r.status_code == 202, r.text
    collect = _wait(client, r.json()["id"], timeout=120)
    assert collect["state"] == "succeeded", collect["message"]
    (demo,) = collect["result"]["outputs"]["recordings"]
    assert demo["task"] == "slide_cube"
    assert client.get(f"/api/recordings/slide_cube/{demo['id']}").json()["stage"] == "kinesthetic"

    params = {"recording": {"task": "slide_cube", "id": demo["id"]}, "k_f": 0.0045}
    replay = client.post("/api/jobs", json={"kind": "replay", "params": params}).json()
    events = _events(client, replay["id"])
    assert events[-1][0] == "done" and events[-1][1]["state"] == "succeeded"
    result = events[-1][1]["result"]
    assert result["outcome"] in ("success", "partial", "failure")
    (made,) = result["outputs"]["recordings"]
    stored = client.get(f"/api/recordings/slide_cube/{made['id']}").json()
    assert stored["stage"] == "replay" and stored["source_id"] == demo["id"]
    assert result["fidelity"]["available"]
    assert stored["fidelity"] == {"reason": None, **result["fidelity"]}  # the stored report
    listed = client.get("/api/jobs", params={"kind": "replay"}).json()
    assert [j["id"] for j in listed] == [replay["id"]]
    if result["outcome"] != "success":
        return  # training uses successful Stage-2 demos only

    train = {"task": "slide_cube", "epochs": 1, "size": "tiny", "batch_size": 8, "run": "tiny-run"}
    job = _wait(
        client, client.post("/api/jobs", json={"kind": "train", "params": train}).json()["id"], 300
    )
    assert job["state"] == "succeeded", job["message"]
    assert job["result"]["episodes"] == 1 and job["progress"] == 1.0
    ev = {"run": "tiny-run", "n": 1}
    job = _wait(
        client, client.post("/api/jobs", json={"kind": "evaluate", "params": ev}).json()["id"], 300
    )
    assert job["state"] == "succeeded", job["message"]
    assert job["result"]["success"] + job["result"]["partial"] + job["result"]["failure"] == 1
    (rollout,) = job["result"]["outputs"]["recordings"]
    assert client.get(f"/api/recordings/slide_cube/{rollout['id']}").json()["stage"] == "rollout"


def test_progress_events_then_done(client_factory) -> None:
    client = client_factory(test_kinds=True)
    job = client.post("/api/jobs", json={"kind": "sleep", "params": {"steps": 5, "dt": 0.1}}).json()
    events = _events(client, job["id"])
    kinds = [e for e, _ in events]
    assert kinds[-1] == "done" and kinds.count("done") == 1 and "progress" in kinds
    fractions = [d["progress"] for _, d in events]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    assert events[-1][1]["result"]["steps"] == 5


def test_cancel_through_the_api(client_factory) -> None:
    client = client_factory(test_kinds=True)
    job = client.post(
        "/api/jobs", json={"kind": "sleep", "params": {"steps": 1000, "dt": 0.05}}
    ).json()
    r = client.post(f"/api/jobs/{job['id']}/cancel")
    assert r.status_code == 200
    assert _wait(client, job["id"])["state"] == "cancelled"
    assert client.post(f"/api/jobs/{job['id']}/cancel").status_code == 409
    assert client.post("/api/jobs/nope/cancel").status_code == 404
    assert client.get("/api/jobs/nope/events").status_code == 404


def test_crashing_job_does_not_take_the_api_down(client_factory) -> None:
    client = client_factory(test_kinds=True)
    job = client.post("/api/jobs", json={"kind": "crash", "params": {"how": "segfault"}}).json()
    done = _wait(client, job["id"])
    assert done["state"] == "failed" and "SIGSEGV" in done["message"]
    assert client.get("/api/health").status_code == 200


BAD_PARAMS = [
    ("replay", {"recording": {"task": "slide_cube", "id": "x"}, "k_f": "NaN"}),
    ("replay", {"recording": {"task": "slide_cube", "id": "x"}, "k_f": "Infinity"}),
    ("replay", {"recording": {"task": "slide_cube", "id": "x"}, "k_f": -0.001}),
    ("replay", {"recording": {"task": "slide_cube", "id": "x"}, "k_f": 0.051}),
    ("replay", {"recording": {"task": "slide_cube", "id": "x"}, "targets": "psychic"}),
    ("replay", {"recording": {"task": "../..", "id": "x"}}),
    ("replay", {"recording": {"task": "slide_cube", "id": "missing"}}),
    ("collect", {"task": "no_such_task"}),
    ("collect", {"task": "slide_cube", "n": 0}),
    ("collect", {"task": "slide_cube", "seed": -1}),
    ("collect", {"task": "slide_cube", "variant": "heavy"}),
    ("collect", {"task": "slide_cube", "typo": 1}),
    ("sweep", {"recording": {"task": "slide_cube", "id": "x"}, "workers": 0}),
    ("recommend", {"task": "slide_cube", "step": 0.0}),
    ("recommend", {"task": "slide_cube", "step": "NaN"}),
    ("recommend", {"task": "slide_cube", "variant": "ood"}),
    ("recommend", {"task": "slide_cube", "n": 0}),
    ("recommend", {"task": "slide_cube"}),  # no demos yet
    ("train", {"task": "slide_cube", "epochs": 0}),
    ("train", {"task": "slide_cube"}),  # no Stage-2 recordings yet
    ("evaluate", {"run": "no-such-run"}),
    ("import", {"upload": "import-0123", "preset": "wonik_ros2"}),  # nothing staged
    ("import", {"upload": "../../etc", "preset": "wonik_ros2"}),
    ("import", {"upload": "import-0123"}),  # no map, no preset
    ("import", {"upload": "import-0123", "preset": "ur5"}),
    ("dance", {}),
]


@pytest.mark.parametrize(("kind", "params"), BAD_PARAMS)
def test_invalid_job_parameters_get_422(client, kind: str, params: dict) -> None:
    body = (
        json.dumps({"kind": kind, "params": params})
        .replace('"NaN"', "NaN")
        .replace('"Infinity"', "Infinity")
    )
    r = client.post("/api/jobs", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422, r.text
    assert r.json()["detail"]
    assert client.get("/api/jobs").json() == []


def test_unknown_task_lists_the_known_ones(client) -> None:
    r = client.post("/api/jobs", json={"kind": "collect", "params": {"task": "no_such_task"}})
    assert "known tasks: " in r.text and "slide_cube" in r.text


def test_job_kinds_are_listed_with_their_schemas(client) -> None:
    kinds = {k["name"]: k for k in client.get("/api/jobs/kinds").json()}
    assert set(kinds) == {
        "collect",
        "replay",
        "sweep",
        "recommend",
        "train",
        "evaluate",
        "export",
        "import",
    }
    assert kinds["replay"]["params_schema"]["properties"]["k_f"]["maximum"] == 0.05


def test_recommend_job_then_the_same_from_the_cache(client, data_dir) -> None:
    from dexforce_core.pipeline import collect

    assert collect("slide_cube", 1, 0, data_dir)["succeeded"] == 1
    params = {"task": "slide_cube", "n": 1, "step": 0.004, "workers": 2}
    jobs = []
    for _ in range(2):
        r = client.post("/api/jobs", json={"kind": "recommend", "params": params})
        assert r.status_code == 202, r.text
        jobs.append(_wait(client, r.json()["id"], timeout=180))
    first, second = (j["result"] for j in jobs)
    assert all(j["state"] == "succeeded" and j["progress"] == 1.0 for j in jobs)
    lo, hi = first["intersection"]
    assert lo <= first["recommended"] <= hi and first["n_demos"] == 1
    assert (first["cached"], second["cached"]) == (False, True)
    assert second["recommended"] == first["recommended"]
