import numpy as np
import pytest
import torch

from dexforce_core.errors import ConfigError
from dexforce_core.learn import DatasetCfg, EpisodeDataset, window_indices

from .episodes import make_episode


def test_window_indices_pad_one_before_and_seven_after_by_repeating_edges():
    windows = window_indices([10], horizon=16, pad_before=1, pad_after=7)
    # starts -1, 0, 1: L - horizon + pad_before + pad_after + 1 = 3 windows
    assert windows.shape == (3, 16)
    assert windows[0].tolist() == [0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 9, 9, 9]
    assert windows[1].tolist() == [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 9, 9, 9, 9]
    assert windows[2].tolist() == [1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 9, 9, 9, 9, 9]


def test_window_indices_offset_later_episodes_and_skip_short_ones():
    windows = window_indices([10, 5, 20], horizon=16, pad_before=1, pad_after=7)
    assert len(windows) == 3 + 0 + 13
    second = windows[3:]
    assert second[0].tolist() == [15] * 2 + list(range(16, 30))
    assert second[-1].tolist() == list(range(26, 35)) + [34] * 7
    assert windows.min() >= 0 and windows.max() == 34


def test_dataset_resamples_to_10hz_and_windows_hold_the_right_frames(episode):
    ds = EpisodeDataset([episode], DatasetCfg(obs="state", action="observed"))
    assert ds.episode_lengths == (10,)  # 30 frames at 30 Hz -> 10 at 10 Hz
    first = ds[0]
    # state = object pose (7) + x_o of 4 fingers; x_o[k] of finger 0 is raw frame 3k.
    x0 = first["obs"]["state"][:, 7].tolist()
    assert x0 == [0.0, 0.0]  # obs steps: padded frame 0, frame 0
    # observed action at step k is x_o at step k + 1 (last frame repeats)
    act = first["action"][:, 0].tolist()
    assert act == [3.0, 3.0] + [3.0 * k for k in range(2, 10)] + [27.0] * 6


def test_force_informed_actions_are_the_targets(episode):
    ds = EpisodeDataset([episode], DatasetCfg(obs="state", action="force_informed"))
    action = ds[1]["action"]
    expected = episode["targets"][::3][[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 9, 9, 9, 9]]
    np.testing.assert_allclose(action.numpy(), expected.reshape(16, -1), rtol=1e-6)


@pytest.mark.parametrize(
    ("obs", "state_dim", "has_image"),
    [
        ("rgb_ft", 4 * 6, True),
        ("rgb_contact", 4, True),
        ("rgb", 0, True),
        ("state_ft", 7 + 4 * 9, False),
        ("state_contact", 7 + 4 * 3 + 4, False),
        ("state", 7 + 4 * 3, False),
    ],
)
@pytest.mark.parametrize("action", ["force_informed", "observed"])
def test_every_variant_has_the_documented_shapes(obs, state_dim, has_image, action):
    ep = make_episode(60, image_hw=32)
    ds = EpisodeDataset([ep, make_episode(45, image_hw=32)], DatasetCfg(obs=obs, action=action))
    item = ds[0]
    assert item["obs"]["state"].shape == (2, state_dim)
    assert item["action"].shape == (16, 12)
    assert ("image" in item["obs"]) == has_image
    batch = ds.get_batch(torch.arange(len(ds)))
    assert batch["action"].shape == (len(ds), 16, 12)
    if has_image:
        img = batch["obs"]["image"]
        assert img.shape == (len(ds), 2, 3, 32, 32) and img.dtype == torch.float32
        assert img.min() >= 0.0 and img.max() <= 1.0
        assert ds.image_shape == (3, 32, 32)


def test_binary_contact_is_force_norm_above_threshold(episode):
    ds = EpisodeDataset([episode], DatasetCfg(obs="state_contact"))
    contact = ds.state[:, -4:]
    # raw frames 0, 3, 6, ...: odd raw frames (3, 9, 15, ...) press finger 0 with 1 N
    assert contact[:, 0].tolist() == [0.0, 1.0] * 5
    assert contact[:, 1:].abs().sum() == 0
    strict = EpisodeDataset([episode], DatasetCfg(obs="state_contact", contact_threshold_n=1.5))
    assert strict.state[:, -4:].abs().sum() == 0


def test_used_fingers_select_columns(episode):
    ds = EpisodeDataset([episode], DatasetCfg(obs="state", fingers=(1, 3)))
    assert ds.state_dim == 7 + 6 and ds.action_dim == 6
    assert ds.state[0, 7].item() == pytest.approx(0.1) and ds.state[0, 10].item() == pytest.approx(
        0.3
    )


def test_goal_follows_the_object_pose_in_state_variants_only(episode):
    goal = np.tile([0.05, 0.04, 0.0], (len(episode["t"]), 1))
    with_goal = dict(episode, goal=goal)
    ds = EpisodeDataset([with_goal], DatasetCfg(obs="state"))
    assert ds.state_dim == 7 + 3 + 12
    np.testing.assert_allclose(ds.state[:, 7:10].numpy(), goal[::3], rtol=1e-6)
    assert EpisodeDataset([with_goal], DatasetCfg(obs="state", goal=False)).state_dim == 7 + 12
    assert EpisodeDataset([episode], DatasetCfg(obs="state")).state_dim == 7 + 12  # no marker
    seen = dict(make_episode(image_hw=8), goal=goal)  # the image shows the marker itself
    assert EpisodeDataset([seen], DatasetCfg(obs="rgb_contact")).state_dim == 4
    with pytest.raises(ConfigError, match=r"goal.*\(T, 3\)"):
        EpisodeDataset([dict(episode, goal=goal[:, :2])], DatasetCfg(obs="state"))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"obs": "depth"}, "allowed: rgb_ft, rgb_contact, rgb, state_ft"),
        ({"action": "joint"}, "allowed: force_informed, observed"),
        ({"horizon": 8}, "exceeds horizon"),
        ({"n_obs_steps": 0}, "n_obs_steps"),
        ({"stride": 0}, "stride"),
        ({"fingers": (0, 0)}, "distinct"),
        ({"contact_threshold_n": -1.0}, "contact_threshold_n"),
        ({"goal": "yes"}, "goal must be true or false"),
    ],
)
def test_invalid_dataset_cfg_raises_config_error(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        DatasetCfg(**kwargs)


def test_bad_episodes_raise_config_error(episode):
    with pytest.raises(ConfigError, match="lacks image"):
        EpisodeDataset([episode], DatasetCfg(obs="rgb"))
    broken = dict(episode, f=episode["f"][:-3])
    with pytest.raises(ConfigError, match="disagree on length"):
        EpisodeDataset([broken], DatasetCfg())
    with pytest.raises(ConfigError, match="too short"):
        EpisodeDataset([make_episode(12)], DatasetCfg())
    with pytest.raises(ConfigError, match="4 fingers"):
        EpisodeDataset([episode], DatasetCfg(fingers=(4,)))
