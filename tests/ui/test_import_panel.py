"""The Import control: a ROS 2 bag (written with rosbags) uploaded over the page's real
websocket becomes a recording that the studio loads; bad maps and a Stage-2 replay of
a hand-only import say what is wrong."""

from __future__ import annotations

import json
import sys
import uuid
from pathlib import Path

import pytest
from ui_testlib import eventually
from viser import _messages

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "interop"))
from ros2_bagmaker import BagSpec, mcap_file, still_truth, write_bag  # noqa: E402

PART = 64 * 1024


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> bytes:
    folder = tmp_path_factory.mktemp("bags") / "still"
    spec = BagSpec(image_topic=None, object_frame=None, duration_s=2.0)
    return mcap_file(write_bag(still_truth(), spec, folder)).read_bytes()


def upload(probe, button, name: str, content: bytes) -> None:
    """Send a file to an upload button as the browser does (start, then parts)."""
    transfer = uuid.uuid4().hex
    parts = [content[i : i + PART] for i in range(0, len(content), PART)]
    uid = button._impl.uuid
    kind = "application/octet-stream"
    probe.send(
        _messages.FileTransferStartUpload(uid, transfer, name, kind, len(parts), len(content))
    )
    for i, part in enumerate(parts):
        probe.send(_messages.FileTransferPart(uid, transfer, i, part))


def test_a_bag_uploaded_on_the_page_is_imported_and_loaded(studio, probe, bag: bytes) -> None:
    panel = studio.importer
    upload(probe, panel.map_button, "bad.json", b'{"preset": "wonik_ros2", "tare_s": [2, 1]}')
    status = lambda: panel.map_status.content  # noqa: E731
    eventually(lambda: "⚠ bad.json" in status() and "tare_s" in status(), what="the map's error")
    rmap = {"preset": "wonik_ros2", "fingers": {"th": {"wrench": "/ft/th/wrench"}}}
    upload(probe, panel.map_button, "map.json", json.dumps(rmap).encode())
    eventually(lambda: panel.map == rmap, what="the map")
    upload(probe, panel.bag_button, "robot.mcap", bag)
    loaded = lambda: studio.playback and studio.playback.primary.task == "ros2"  # noqa: E731
    pb = eventually(lambda: studio.playback if loaded() else None, timeout=90, what="the import")
    assert pb.primary.meta.extra["ros2"]["file"] == "robot.mcap"
    assert pb.primary.fingers == ("ff", "th") and pb.primary.scene is not None
    eventually(lambda: "**Imported** 60 frames" in panel.progress.status.content, what="summary")
    assert not any((studio.services.store.data_dir / ".tmp" / "imports").iterdir())
    # Stage 2 of a hand-only import: refused, saying why and what to do
    probe.click(studio.tuning.replay_button)
    eventually(
        lambda: "without --task" in studio.tuning.replay_progress.status.content,
        what="the replay refusal",
    )


def test_no_map_and_no_preset_is_refused_at_once(studio, probe, bag: bytes) -> None:
    panel = studio.importer
    probe.set_gui(panel.preset, "(map file only)")
    eventually(lambda: panel.preset_name is None, what="no preset")
    upload(probe, panel.bag_button, "robot.mcap", bag)
    eventually(lambda: "give a map or a preset" in panel.progress.status.content, what="refusal")
    assert not any((studio.services.store.data_dir / ".tmp" / "imports").iterdir())
