"""Bad input: each gets an error that names what is wrong, and nothing is written."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from ros2_bagmaker import mcap_file

from dexforce_core.errors import ConfigError, DexForceError, NotFoundError, RecordingError
from dexforce_core.interop import load_map
from dexforce_core.interop.ros2_import import import_bag
from dexforce_core.recording import RecordingReader


def _nothing_written(data_dir: Path) -> None:
    assert [p for p in data_dir.rglob("*")] == [], list(data_dir.rglob("*"))


def _fails(data_dir: Path, error: type[Exception], match: str, source: Path, **kw) -> None:
    kw.setdefault("preset", "wonik_ros2")
    with pytest.raises(error, match=match):
        import_bag(source, data_dir, **kw)
    _nothing_written(data_dir)


def test_a_map_naming_a_joint_the_bag_lacks(short_mcap, data_dir) -> None:
    joints = dict(load_map(preset="wonik_ros2").joints)
    joints["ah_joint_thumb0"] = joints.pop("ah_joint00")
    _fails(data_dir, ConfigError, "has no joint ah_joint_thumb0 .*its joints: .*ah_joint01",
           short_mcap, map={"preset": "wonik_ros2", "joints": joints})  # fmt: skip


def test_a_map_naming_a_topic_the_bag_lacks(short_mcap, data_dir) -> None:
    rmap = {"preset": "wonik_ros2", "fingers": {"ff": {"wrench": "/ft/index/wrench"}}}
    _fails(data_dir, ConfigError, r"ff wrench topic /ft/index/wrench is not in .*/ft/ff/wrench",
           short_mcap, map=rmap)  # fmt: skip


def test_a_topic_of_the_wrong_message_type(short_mcap, data_dir) -> None:
    rmap = {"preset": "wonik_ros2", "joint_states": "/ft/th/wrench"}
    wrong = "/ft/th/wrench carries geometry_msgs/msg/WrenchStamped; it must be sensor_msgs/msg/Joi"
    _fails(data_dir, ConfigError, wrong, short_mcap, map=rmap)
    rmap = {"preset": "wonik_ros2", "image": {"topic": "/joint_states"}}
    _fails(data_dir, ConfigError, "it must be sensor_msgs/msg/CompressedImage",
           short_mcap, map=rmap)  # fmt: skip


def test_a_file_with_no_wrench_topics(make_bag, data_dir) -> None:
    bag = make_bag("no_wrench", wrench={}, duration_s=1.0, image_topic=None)
    _fails(data_dir, RecordingError, "has no geometry_msgs/msg/WrenchStamped topic.*/joint_states",
           mcap_file(bag))  # fmt: skip


def test_stamps_going_backwards(make_bag, data_dir) -> None:
    """Found at 3 s, long after the recording was started: the partial file goes too."""
    bag = make_bag("backwards", backwards="/ft/th/wrench", backwards_at=1500, image_topic=None)
    _fails(data_dir, RecordingError, r"/ft/th/wrench: header.stamp goes backwards at message",
           mcap_file(bag), task="grasp_battery",
           map={"preset": "wonik_ros2", "object": {"tf_frame": "battery"}})  # fmt: skip


def test_a_truncated_mcap_is_salvaged_up_to_the_cut(make_bag, data_dir, tmp_path) -> None:
    whole = mcap_file(make_bag("wonik"))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole.read_bytes()[: int(whole.stat().st_size * 0.6)])
    result = import_bag(cut, data_dir, preset="wonik_ros2")
    assert "damaged" in result["ended"] and "read stopped at byte" in result["ended"]
    assert 30 < result["frames"] < 120
    with RecordingReader(result["recording"], validate=True) as r:  # a whole, valid file
        assert "damaged" in r.meta.extra["ros2"]["ended"]


def test_a_truncated_mcap_with_nothing_usable(make_bag, data_dir, tmp_path) -> None:
    whole = mcap_file(make_bag("wonik"))
    cut = tmp_path / "stub.mcap"
    cut.write_bytes(whole.read_bytes()[:3000])
    _fails(data_dir, RecordingError, "cut.mcap|stub.mcap", cut)


@pytest.mark.parametrize("content", [b"not a bag at all\n", b"\x89PNG\r\n\x1a\n" + bytes(100), b""])
def test_a_file_that_is_not_a_bag(data_dir, tmp_path, content: bytes) -> None:
    path = tmp_path / "thing.mcap"
    path.write_bytes(content)
    _fails(data_dir, RecordingError, "thing.mcap is not a ROS 2 bag: expected an MCAP file", path)


def test_a_studio_recording_is_not_a_ros2_bag(studio_recording, data_dir) -> None:
    _fails(
        data_dir, RecordingError, "has no geometry_msgs/msg/WrenchStamped topic", studio_recording
    )


def test_folders_and_missing_paths(data_dir, tmp_path) -> None:
    _fails(data_dir, RecordingError, "without metadata.yaml", tmp_path)
    _fails(data_dir, NotFoundError, "no such file", tmp_path / "nope.mcap")


@pytest.mark.parametrize(
    ("rmap", "match"),
    [
        ({"preset": "wonik_ros2", "fingers": {"ff": {"mount": {"pos": [0, math.nan, 0]}}}},
         "fingers.ff.mount.pos"),
        ({"preset": "wonik_ros2", "tare_s": [0.5, 0.2]}, "tare_s"),
        ({"preset": "wonik_ros2", "fingers": {"ff": {"convention": "pull"}}},
         "fingers.ff.convention: Input should be 'environment_on_tip' or 'tip_on_environment'"),
        ({"preset": "ur5"}, "unknown preset 'ur5'; allowed: wonik_ros2, simlab_v4"),
        ({"preset": "wonik_ros2", "joint": "/x"}, "joint: Extra inputs are not permitted"),
        ({"preset": "wonik_ros2", "fingers": {"index": {"wrench": "/x"}}}, "fingers.index"),
    ],
)  # fmt: skip
def test_a_bad_map(short_mcap, data_dir, rmap: dict, match: str) -> None:
    _fails(data_dir, ConfigError, match, short_mcap, map=rmap, preset=None)


def test_every_error_is_one_of_ours(data_dir, tmp_path) -> None:
    """Random bytes after a valid MCAP magic: still one of our errors, nothing written."""
    path = tmp_path / "noise.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 40)
    with pytest.raises(DexForceError):
        import_bag(path, data_dir, preset="wonik_ros2")
    _nothing_written(data_dir)


def test_without_the_ros2_extra_the_error_says_how_to_install_it() -> None:
    from dexforce_core.interop.ros2_bag import Ros2Unavailable, require

    with pytest.raises(Ros2Unavailable, match=r"pip install 'dexforce-studio\[ros2\]'"):
        require("rosbags_not_installed_here.highlevel")
