"""End to end on real recordings: Stage-2 replays -> train (tiny) -> closed-loop rollouts."""

import json

import numpy as np
import pytest

from dexforce_core.errors import ConfigError
from dexforce_core.learn.data import episode_from_recording
from dexforce_core.learn.runs import evaluate, train_policy
from dexforce_core.pipeline import collect, replay
from dexforce_core.recording import RecordingReader


@pytest.fixture(scope="module")
def replays(tmp_path_factory):
    data = tmp_path_factory.mktemp("data")
    demos = collect("slide_cube", 2, 0, data)["recordings"]
    return data, [replay(p, data, images=True)["recording"] for p in demos]


def test_episode_from_replay_has_features(replays):
    _, paths = replays
    ep = episode_from_recording(paths[0], images=True)
    T = len(ep["t"])
    assert ep["x_o"].shape == (T, 1, 3) and ep["targets"].shape == (T, 1, 3)
    assert ep["object_pose"].shape == (T, 7) and ep["image"].shape == (T, 128, 128, 3)
    assert episode_from_recording(paths[0], images=True) is not ep  # a copy of the cached dict
    # slide_cube draws a goal marker 3 cm towards the palm from the cube's start
    init = RecordingReader(paths[0]).meta.extra["init"]
    assert ep["goal"].shape == (T, 3)
    np.testing.assert_allclose(ep["goal"][:, 0], init["goal_x"])
    assert ep["goal"][0, 0] == pytest.approx(ep["object_pose"][0, 0] - 0.03, abs=1e-4)


@pytest.mark.parametrize("observation", ["state_ft", "rgb_ft"])
def test_train_then_evaluate_records_labelled_rollouts(replays, tmp_path, observation):
    data, paths = replays
    progress = []
    summary = train_policy(
        paths,
        tmp_path / "run",
        observation=observation,
        epochs=2,
        size="tiny",
        batch_size=16,
        progress=lambda f, m: progress.append((f, m)),
    )
    assert summary["task"] == "slide_cube" and summary["epochs"] == 2
    assert progress and progress[-1][0] == pytest.approx(1.0) and "loss=" in progress[-1][1]
    result = evaluate(tmp_path / "run", data, n=1, seed=10_000)
    assert result["success"] + result["partial"] + result["failure"] == 1
    reader = RecordingReader(result["recordings"][0], validate=True)
    assert reader.meta.stage == "rollout" and reader.meta.success in (
        "success",
        "partial",
        "failure",
    )
    assert np.isfinite(reader.arrays()["targets"]).all()
    saved = json.loads((tmp_path / "run" / "eval-default.json").read_text())
    assert saved["n"] == 1 and saved["observation"] == observation


def test_goal_marker_is_a_state_observation_unless_turned_off(replays, tmp_path):
    data, paths = replays
    dims = {}
    for goal in (True, False):
        summary = train_policy(
            paths, tmp_path / str(goal), epochs=1, size="tiny", batch_size=16, goal=goal
        )
        assert summary["goal"] is goal
        config = json.loads((tmp_path / str(goal) / "config.json").read_text())
        assert config["dataset"]["goal"] is goal
        dims[goal] = config["policy"]["state_dim"]
        # the rollout builds the same observation the policy was trained on
        result = evaluate(tmp_path / str(goal), data, n=1, seed=10_001)
        assert result["success"] + result["partial"] + result["failure"] == 1
    assert dims[True] == dims[False] + 3


def test_train_rejects_bad_arguments(replays, tmp_path):
    _, paths = replays
    with pytest.raises(ConfigError, match="model size"):
        train_policy(paths, tmp_path / "r", size="huge")
    with pytest.raises(ConfigError, match="obs variant"):
        train_policy(paths, tmp_path / "r", observation="depth")


def test_rollout_outcomes_do_not_depend_on_the_pool(replays, tmp_path, ray_cluster):
    data, paths = replays
    train_policy(paths, tmp_path / "run", epochs=2, size="tiny", batch_size=16)
    runs = [
        evaluate(tmp_path / "run", tmp_path / f"{b}{w}", n=2, workers=w, backend=b)
        for b, w in (("local", 1), ("local", 2), ("ray", 2))
    ]
    targets = [[RecordingReader(p).arrays()["targets"] for p in r["recordings"]] for r in runs]
    labels = [[RecordingReader(p).meta.success for p in r["recordings"]] for r in runs]
    assert labels[0] == labels[1] == labels[2]
    assert [RecordingReader(p).meta.seed for p in runs[1]["recordings"]] == [10_000, 10_001]
    for other in targets[1:]:  # the very same actions, wherever each rollout ran
        for a, b in zip(targets[0], other, strict=True):
            np.testing.assert_array_equal(a, b)
    # The GPU path on the CPU: both rollouts in lockstep, one batched inference per plan;
    # each keeps its own noise, so its first plan is the unbatched one up to float sums.
    both = evaluate(tmp_path / "run", tmp_path / "lockstep", n=2, batch=2, device="cpu")
    assert both["success"] + both["partial"] + both["failure"] == 2
    for path, alone in zip(both["recordings"], targets[0], strict=True):
        reader = RecordingReader(path, validate=True)
        assert reader.meta.stage == "rollout" and reader.meta.seed in (10_000, 10_001)
        np.testing.assert_allclose(reader.arrays()["targets"][:3], alone[:3], atol=1e-5)


def test_cli_train_selects_replays_by_their_metadata_not_their_names(replays, tmp_path):
    """A replay renamed (or uploaded under any name) is still a replay; a demo named like a
    replay is not."""
    import shutil
    import subprocess
    import sys

    data, paths = replays
    kin = sorted(p for p in (data / "slide_cube").glob("kin-*.mcap"))[0]
    ours = tmp_path / "data" / "slide_cube"
    ours.mkdir(parents=True)
    shutil.copy(paths[0], ours / "from-the-lab.mcap")
    shutil.copy(kin, ours / "rep-looks-like-a-replay.mcap")
    cmd = [sys.executable, "-m", "studio_ui.cli", "train", "slide_cube", "--data-dir",
           str(tmp_path / "data"), "--size", "tiny", "--epochs", "1", "--run", "r"]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stderr[-2000:]
    run = json.loads((tmp_path / "data" / "policies" / "r" / "run.json").read_text())
    assert run["recordings"] == ["from-the-lab.mcap"]


def test_evaluate_takes_a_count_not_a_bool(tmp_path):
    with pytest.raises(ConfigError, match="n must be an integer"):
        evaluate(tmp_path, tmp_path, n=True)
