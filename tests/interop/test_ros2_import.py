"""Importing real-robot ROS 2 bags: bags written with rosbags from a simulated demo (the
ground truth, `ros2_bagmaker`) with every perturbation of issue 13 come back as that demo:
x_o within 0.1 mm, f within the sensor noise once tared, the object where it started."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from ros2_bagmaker import (
    EPOCH_NS,
    BagSpec,
    Truth,
    driver_joint_names,
    image_level,
    mcap_file,
    point_messages,
    write_bag,
)

from dexforce_core.errors import ConfigError
from dexforce_core.hand import model_from_scene_xml
from dexforce_core.interop import load_map
from dexforce_core.interop.ros2_bag import open_bag
from dexforce_core.interop.ros2_import import import_bag
from dexforce_core.interop.ros2_targets import targets_in_palm
from dexforce_core.kinds import FINGERS
from dexforce_core.pipeline import load_demo, replay
from dexforce_core.recording import RecordingReader

NOISE_N = BagSpec().noise_n
IMAGE_TOPIC = BagSpec().image_topic
WONIK_MAP = {
    "preset": "wonik_ros2",
    "object": {"tf_frame": "battery"},
    "image": {"topic": IMAGE_TOPIC},
}


def _read(path: str) -> tuple[dict, object]:
    with RecordingReader(path) as r:
        return r.arrays(), r.meta


def _truth_times(meta, t: np.ndarray) -> np.ndarray:
    """The sim times of a recording's frames (the bag's clock starts at EPOCH_NS)."""
    return (meta.extra["ros2"]["start_ns"] - EPOCH_NS) / 1e9 + t


def _assert_recovers(truth: Truth, arrays: dict, meta, tol_f: float = NOISE_N) -> None:
    idx = [FINGERS.index(f) for f in meta.fingers]
    ts = _truth_times(meta, arrays["t"])
    err_x = np.linalg.norm(arrays["x_o"] - truth.at("tips", ts)[:, idx], axis=-1)
    assert err_x.max() < 1e-4, err_x.max()
    err_f = arrays["f"] - truth.at("f_w", ts)[:, idx]
    rms = np.sqrt((err_f**2).mean(axis=0))
    assert rms.max() < 1.2 * tol_f, rms
    assert np.abs(err_f).max() < 5 * tol_f
    assert np.abs(truth.at("f_w", ts)[:, idx]).max() > 1.0  # the demo presses: f is not ~0
    np.testing.assert_allclose(arrays["q"], truth.at("q", ts), atol=3e-3)


@pytest.fixture(scope="module")
def wonik(make_bag, tmp_path_factory) -> tuple[Path, dict, dict]:
    """The default bag (Wonik names, every perturbation) imported from its MCAP file with
    --task grasp_battery: (bag folder, result, progress calls)."""
    bag = make_bag("wonik")
    calls: list[tuple[float, str]] = []
    out = tmp_path_factory.mktemp("wonik-data")
    result = import_bag(
        mcap_file(bag), out, map=WONIK_MAP, task="grasp_battery",
        progress=lambda f, m: calls.append((f, m)),
    )  # fmt: skip
    return bag, result, {"calls": calls}


def test_wonik_preset_recovers_the_demo(wonik, truth: Truth) -> None:
    bag, result, _ = wonik
    arrays, meta = _read(result["recording"])
    assert meta.task == "grasp_battery" and meta.stage == "kinesthetic"
    assert meta.fingers == ("ff", "th")
    _assert_recovers(truth, arrays, meta)
    assert result["frames"] == len(arrays["t"]) >= int(4.4 * 30)
    np.testing.assert_allclose(np.diff(arrays["t"]), 1 / 30, atol=1e-9)


def test_metadata_names_the_source_the_map_and_its_hash(wonik) -> None:
    bag, result, _ = wonik
    _, meta = _read(result["recording"])
    ros2 = meta.extra["ros2"]
    assert meta.extra["source"] == "ros2"
    assert ros2["map"] == load_map(WONIK_MAP).to_json()
    assert ros2["file"] == mcap_file(bag).name
    assert ros2["sha256"] == hashlib.sha256(mcap_file(bag).read_bytes()).hexdigest()
    with open_bag(bag) as b:
        counts = {t: i.count for t, i in b.topics.items()}
    for topic in ("/joint_states", "/ft/ff/wrench", "/ft/th/wrench"):
        report = ros2["topics"][topic]
        assert report["messages"] == counts[topic] and report["zero_stamps"] == 0
    assert ros2["ended"] is None


def test_the_object_starts_where_the_tf_says(wonik, truth: Truth) -> None:
    _, result, _ = wonik
    _, meta = _read(result["recording"])
    init = meta.extra["init"]
    np.testing.assert_allclose(init["battery_xy"], truth.init["battery_xy"], atol=1e-9)
    assert init["yaw"] == pytest.approx(truth.init["yaw"], abs=1e-9)
    demo = load_demo(result["recording"])  # replayable: it has an initial configuration
    assert demo.init == init


def test_tf_cross_check_measures_the_urdf_difference(wonik) -> None:
    """Wonik's URDF puts the index base 1.542 mm from Menagerie's; the thumb agrees."""
    _, result, _ = wonik
    check = result["tf_check"]
    assert check["th"]["max_mm"] < 0.01 and check["th"]["n"] >= 8
    assert check["ff"]["max_mm"] == pytest.approx(1.542, abs=0.05)
    assert result["warnings"] == []


def test_each_frame_gets_the_nearest_image(wonik) -> None:
    _, result, _ = wonik
    with RecordingReader(result["recording"]) as r:
        arrays = r.arrays()
        t_img = arrays["image_t"]
        assert 1 <= len(arrays["t"]) - len(t_img) <= 2  # the dropped image's frame(s)
        for t in t_img[::20]:
            img = r.image_at(float(t))
            assert img.shape == (256, 256, 3)  # grasp_battery's image size
            k = int(round(t * 30))
            nearest = [j for j in (k - 1, k, k + 1) if abs(img.mean() - image_level(j)) < 3]
            assert nearest == [k], (t, img.mean())


def test_progress_is_monotone_and_ends_at_one(wonik) -> None:
    fractions = [f for f, _ in wonik[2]["calls"]]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and len(fractions) >= 3


def test_an_imported_task_demo_replays_in_simulation(wonik, tmp_path: Path) -> None:
    out = replay(wonik[1]["recording"], tmp_path)
    _, meta = _read(out["recording"])
    assert meta.stage == "replay" and meta.source_id == wonik[1]["id"]


def test_simlab_preset_from_a_rosbag2_folder_without_task(make_bag, truth, data_dir) -> None:
    bag = make_bag(
        "simlab",
        urdf="simlab_v4",
        names=driver_joint_names("simlab_v4"),
        joint_topic="/allegroHand_0/joint_states",
        image_topic=None,
        object_frame=None,
        storage="sqlite3",
    )
    result = import_bag(bag, data_dir, preset="simlab_v4")
    arrays, meta = _read(result["recording"])
    assert Path(result["recording"]).parent == data_dir / "ros2" and meta.task == "ros2"
    assert meta.fingers == ("ff", "th") and "init" not in meta.extra
    assert result["warnings"] == ["the bag has no wrench topic for mf, rf (preset fingers skipped)"]
    _assert_recovers(truth, arrays, meta)
    assert max(c["max_mm"] for c in result["tf_check"].values()) < 0.01  # Menagerie = simlab
    with RecordingReader(result["recording"]) as r:
        model = model_from_scene_xml(r.scene_xml)  # the studio draws the hand from it
    assert model.joint("thj3").id >= 0 and model.ngeom > 20
    with pytest.raises(ConfigError, match="--task"):
        replay(result["recording"], data_dir)


CUSTOM_NAMES = {f"{f}j{k}": f"hand/{f}_{k}" for f in FINGERS for k in range(4)}
CUSTOM_RPY = {
    "ff": (0.4, -0.3, 1.2),
    "mf": (0.0, 0.0, 3.1),
    "rf": (1.57, 0.0, 0.0),
    "th": (-0.6, 0.9, 0.2),
}


def test_a_hand_written_map_four_fingers(make_bag, truth, data_dir, tmp_path) -> None:
    """Its own names, every finger's sensor mounted turned, readings of the force on the
    environment, camera stamps all zero (log times then)."""
    wrench = {f: f"/sensors/{f}/ft" for f in FINGERS}
    bag = make_bag(
        "custom", urdf="simlab_v4", names=CUSTOM_NAMES, joint_topic="/hand/joints", wrench=wrench,
        mount_rpy=CUSTOM_RPY, convention="tip_on_environment", zero_image_stamps=True,
        object_frame=None,
    )  # fmt: skip
    fingers = {
        f: {
            "wrench": wrench[f],
            "convention": "tip_on_environment",
            "mount": {"pos": [0.0, 0.0, 0.027], "rpy": list(CUSTOM_RPY[f])},
            "tf_frame": f"link_{4 * k + 3}.0_tip",
            "tf_point": [0, 0, 0.0423 if f == "th" else 0.0267],
        }
        for k, f in enumerate(FINGERS)
    }
    rmap = {
        "joint_states": "/hand/joints",
        "joints": {bag_name: studio for studio, bag_name in CUSTOM_NAMES.items()},
        "palm_frame": "palm_link",
        "fingers": fingers,
        "image": {"topic": IMAGE_TOPIC, "size": 64},
    }
    path = tmp_path / "map.json"
    path.write_text(json.dumps(rmap))
    result = import_bag(mcap_file(bag), data_dir, map=path)
    arrays, meta = _read(result["recording"])
    assert meta.fingers == FINGERS
    _assert_recovers(truth, arrays, meta)
    assert meta.extra["ros2"]["topics"][IMAGE_TOPIC]["zero_stamps"] > 100
    assert result["images"] >= len(arrays["t"]) - 2
    assert max(c["max_mm"] for c in result["tf_check"].values()) < 0.01


def test_a_wrong_finger_mapping_shows_up_as_centimetres(make_bag, data_dir) -> None:
    bag = make_bag("wonik")
    joints = load_map(preset="wonik_ros2").joints
    flip = {"ff": "mf", "mf": "ff"}
    swapped = {name: flip.get(s[:2], s[:2]) + s[2:] for name, s in joints.items()}
    result = import_bag(mcap_file(bag), data_dir, map={"preset": "wonik_ros2", "joints": swapped})
    assert result["tf_check"]["ff"]["max_mm"] > 10.0
    assert any("ff: the fingertip in /tf is up to" in w for w in result["warnings"])


def test_a_real_stage2_bag_comes_back_as_a_replay(wonik, truth, tmp_path) -> None:
    """The robot tracked the targets `dexforce targets` made (zero stamps: timed by
    arrival); its bag imports as a replay whose targets are those x_f, which trains an
    image policy (the real robot does not track the object: no state observations)."""
    demo, _ = _read(wonik[1]["recording"])
    _, x_b = targets_in_palm(demo, 0.0045)
    log_ns = EPOCH_NS + round(0.05e9) + np.round(demo["t"] * 1e9).astype(np.int64)
    extra = []
    for i, f in enumerate(("ff", "th")):
        extra += point_messages(f"/dexforce/targets/{f}", log_ns, x_b[:, i], "ah_palm_link")
    bag = write_bag(truth, BagSpec(), tmp_path / "replay_bag", extra=extra)
    result = import_bag(
        bag, tmp_path / "data", map=WONIK_MAP, task="grasp_battery", stage="replay",
        source_id=wonik[1]["id"],
    )  # fmt: skip
    arrays, meta = _read(result["recording"])
    assert meta.stage == "replay" and meta.source_id == wonik[1]["id"]
    sent_t = (log_ns - EPOCH_NS) / 1e9 - (meta.extra["ros2"]["start_ns"] - EPOCH_NS) / 1e9
    x_f_w = demo["x_o"] + 0.0045 * demo["f"]
    for i in range(2):
        for a in range(3):
            expected = np.interp(arrays["t"], sent_t, x_f_w[:, i, a])
            inside = (arrays["t"] >= sent_t[0]) & (arrays["t"] <= sent_t[-1])
            np.testing.assert_allclose(arrays["targets"][inside, i, a], expected[inside], atol=1e-9)
    from dexforce_core.learn.data import episode_from_recording
    from dexforce_core.learn.dataset import DatasetCfg, EpisodeDataset

    dataset = EpisodeDataset([episode_from_recording(result["recording"], images=True)],
                             DatasetCfg(obs="rgb_ft"))  # fmt: skip
    assert len(dataset) > 0 and dataset.image_shape == (3, 256, 256)
    with pytest.raises(ConfigError, match="lacks object_pose"):
        EpisodeDataset([episode_from_recording(result["recording"])], DatasetCfg(obs="state_ft"))
    from dexforce_core.interop.export import export  # and it leaves the studio as data

    for fmt, out in (("lerobot", tmp_path / "lerobot"), ("zarr", tmp_path / "ds.zarr")):
        summary = export(fmt, [result["recording"]], out, fps=10)
        assert summary["episodes"] == 1 and summary["frames"] == len(arrays["t"][::3])


def test_an_import_compiles_from_its_own_attachments(studio_recording: Path) -> None:
    """The hand-only scene of a task-less import travels with its meshes, as the sim's do."""
    import mujoco

    with RecordingReader(studio_recording) as rec:
        xml, assets = rec.scene_xml, rec.scene_assets()
    assert xml and assets and all(name.endswith(".stl") for name in assets)
    model = mujoco.MjModel.from_xml_string(xml, assets)
    assert model.nmesh == len(assets) > 0
