"""The recordings API over a real TestClient and real MCAP files in tmp_path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from server_testlib import make_recording

from dexforce_core.recording import OUTCOMES, RecordingReader
from server.schemas import Label


def test_list_filters_by_task_stage_and_label(client, data_dir: Path) -> None:
    make_recording(data_dir / "slide_cube" / "a.mcap", stage="kinesthetic", success="success")
    make_recording(data_dir / "slide_cube" / "b.mcap", stage="replay")
    make_recording(
        data_dir / "flip_box" / "c.mcap", task="flip_box", stage="replay", success="failure"
    )
    ids = lambda **q: [r["id"] for r in client.get("/api/recordings", params=q).json()]  # noqa: E731
    assert ids() == ["c", "a", "b"]
    assert ids(task="slide_cube") == ["a", "b"]
    assert ids(stage="replay") == ["c", "b"]
    assert ids(label="unlabelled") == ["b"]
    assert ids(stage="replay", label="failure") == ["c"]
    assert client.get("/api/recordings", params={"label": "great"}).status_code == 422


def test_meta_and_download(client, recording: Path) -> None:
    r = client.get("/api/recordings/slide_cube/demo-1")
    assert r.status_code == 200
    body = r.json()
    assert body["n_frames"] == 90 and body["meta"]["fingers"] == ["ff"]
    assert body["stage"] == "kinesthetic" and body["label"] == "unlabelled"
    file = client.get("/api/recordings/slide_cube/demo-1/file")
    assert file.status_code == 200 and file.content == recording.read_bytes()


def test_annotate_writes_labels_into_the_file(client, recording: Path) -> None:
    body = {
        "success": "partial",
        "notes": "slipped",
        "trim": [0.5, 2.0],
        "events": [{"t0": 1, "t1": 1.5, "label": "slip"}],
    }
    r = client.post("/api/recordings/slide_cube/demo-1/annotate", json=body)
    assert r.status_code == 200, r.text
    assert r.json()["label"] == "partial"
    with RecordingReader(recording) as rec:
        assert rec.meta.success == "partial" and rec.trim == (0.5, 2.0)
        assert "slip" in [e.label for e in rec.events()]
    detail = client.get("/api/recordings/slide_cube/demo-1").json()
    assert {e["kind"] for e in detail["events"]} >= {"outcome", "trim", "annotation"}
    bad = client.post("/api/recordings/slide_cube/demo-1/annotate", json={"trim": [2, 1]})
    assert bad.status_code == 422


def test_frames_are_windowed_and_decimated(client, recording: Path) -> None:
    r = client.get(
        "/api/recordings/slide_cube/demo-1/frames", params={"t0": 1.0, "t1": 2.0, "max_points": 7}
    )
    assert r.status_code == 200
    body = r.json()
    t = np.array(body["t"])
    assert len(t) == 7 and t[0] >= 1.0 - 1e-9 and t[-1] <= 2.0 + 1e-9
    assert np.array(body["x_o"]).shape == (7, 1, 3) and np.array(body["contact"]).shape == (7, 1)
    full = client.get(
        "/api/recordings/slide_cube/demo-1/frames", params={"max_points": 10_000}
    ).json()
    assert len(full["t"]) == 90


def test_targets_follow_k_f(client, recording: Path) -> None:
    q = {"k_f": 0.01, "max_points": 90}
    body = client.get("/api/recordings/slide_cube/demo-1/targets", params=q).json()
    frames = client.get(
        "/api/recordings/slide_cube/demo-1/frames", params={"max_points": 90}
    ).json()
    expected = np.array(frames["x_o"]) + 0.01 * np.array(frames["f"])
    np.testing.assert_allclose(np.array(body["targets"]), expected)
    for bad in ("nan", "inf", "-0.001", "0.06", "abc"):
        r = client.get("/api/recordings/slide_cube/demo-1/targets", params={"k_f": bad})
        assert r.status_code == 422, bad


def test_upload_raw_and_multipart(client, data_dir: Path, tmp_path: Path) -> None:
    src = make_recording(tmp_path / "elsewhere" / "mine.mcap", stage="replay").read_bytes()
    raw = client.post(
        "/api/recordings?id=up-raw",
        content=src,
        headers={"content-type": "application/octet-stream"},
    )
    assert raw.status_code == 201, raw.text
    assert (
        raw.json()["id"] == "up-raw"
        and (data_dir / "slide_cube" / "up-raw.mcap").read_bytes() == src
    )
    multi = client.post("/api/recordings", files={"file": ("mine.mcap", src)}, data={"note": "x"})
    assert multi.status_code == 201, multi.text
    assert multi.json()["id"] == "mine"  # the file name, when it is a free, valid id
    again = client.post("/api/recordings?id=up-raw", content=src)
    assert again.status_code == 409
    assert not any((data_dir / ".tmp").iterdir())


def test_delete(client, recording: Path) -> None:
    assert client.delete("/api/recordings/slide_cube/demo-1").status_code == 204
    assert not recording.exists()
    assert client.get("/api/recordings/slide_cube/demo-1").status_code == 404
    assert client.delete("/api/recordings/slide_cube/demo-1").status_code == 404


def test_partial_recordings_are_salvaged_at_start(client_factory, data_dir: Path) -> None:
    path = make_recording(data_dir / "slide_cube" / "cut.mcap")
    partial = path.with_name("cut.mcap.partial")
    data = path.read_bytes()
    path.unlink()
    partial.write_bytes(data[: len(data) * 2 // 3])
    client = client_factory()
    listed = [r["id"] for r in client.get("/api/recordings").json()]
    assert "cut" in listed and not partial.exists()


def test_label_schema_matches_the_recording_contract() -> None:
    assert set(Label.__args__) == set(OUTCOMES)


def test_durations_carry_no_float_noise(client, data_dir):
    from dexforce_core.recording import Frame, RecordingMeta, RecordingWriter

    path = data_dir / "slide_cube" / "long.mcap"
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = RecordingMeta(task="slide_cube", seed=0, stage="kinesthetic", fingers=("ff",))
    t = 0.0
    with RecordingWriter(path, meta, joint_names=("a",), scene_xml="<mujoco/>") as w:
        for _ in range(1801):  # 60 s at 30 Hz, time summed in 1/480 s physics steps
            zeros = np.zeros((1, 3))
            w.write(Frame(t=t, x_o=zeros, f=zeros, moment=zeros, contact=np.zeros(1, bool),
                          q=np.zeros(1), qd=np.zeros(1), tau=np.zeros(1)))  # fmt: skip
            for _ in range(16):
                t += 1 / 480
        w.finish()
    assert t != 60.0  # the noise is real
    listed = client.get("/api/recordings/slide_cube/long").json()
    assert listed["duration"] == 60.0
