import dataclasses

import pytest
import torch

from dexforce_core.errors import ConfigError
from dexforce_core.learn import (
    DatasetCfg,
    DiffusionPolicy,
    DiffusionPolicyCfg,
    EpisodeDataset,
    MinMaxNormalizer,
)
from dexforce_core.learn.config_json import from_json_dict, to_json_dict

from .episodes import smooth_episode


def _policy(obs: str = "state_ft", image_hw: int | None = None, **overrides):
    ds = EpisodeDataset([smooth_episode(image_hw=image_hw)], DatasetCfg(obs=obs))
    cfg = dataclasses.replace(
        DiffusionPolicyCfg.tiny(ds.state_dim, ds.action_dim, ds.image_shape), **overrides
    )
    torch.manual_seed(0)
    return DiffusionPolicy(cfg, MinMaxNormalizer.fit(ds.normalizer_data())), ds


def test_cfg_round_trips_through_json():
    cfg = DiffusionPolicyCfg(43, 12, image_shape=(3, 128, 128), down_dims=(64, 128, 256))
    assert from_json_dict(DiffusionPolicyCfg, to_json_dict(cfg)) == cfg


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"down_dims": (60, 128)}, "multiples of n_groups"),
        ({"horizon": 10}, "multiple of 4"),
        ({"kernel_size": 4}, "odd"),
        ({"beta_schedule": "cosine"}, "allowed: squaredcos_cap_v2, linear, scaled_linear"),
        ({"prediction_type": "v_prediction"}, "allowed: epsilon"),
        ({"num_inference_steps": 101}, "num_inference_steps"),
        ({"image_shape": (128, 128, 3)}, r"\(3, H, W\)"),
        ({"state_dim": 0}, "state_dim >= 1"),
        ({"crop_ratio": 1.5}, "crop_ratio"),
    ],
)
def test_invalid_policy_cfg_raises_config_error(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        DiffusionPolicyCfg(**{"state_dim": 43, "action_dim": 12, **kwargs})


def test_unknown_json_field_lists_the_allowed_ones():
    with pytest.raises(ConfigError, match="unknown DiffusionPolicyCfg field.*allowed: state_dim"):
        from_json_dict(DiffusionPolicyCfg, {"state_dim": 3, "action_dim": 2, "n_layers": 4})


def test_tiny_model_overfits_a_few_windows():
    policy, ds = _policy()
    batch = ds.get_batch(torch.tensor([0, 8]).repeat(8))
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-3)

    def fixed_noise_loss() -> float:
        torch.manual_seed(123)  # same noise and steps every time
        with torch.no_grad():
            return policy.compute_loss(ds.get_batch(torch.tensor([0, 8]).repeat(32))).item()

    before = fixed_noise_loss()
    for step in range(1, 501):
        loss = policy.compute_loss(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if step % 50 == 0 and fixed_noise_loss() <= before / 10:
            break
    assert fixed_noise_loss() <= before / 10, (
        f"loss only fell from {before} to {fixed_noise_loss()}"
    )


def test_predict_action_shapes_and_units():
    policy, ds = _policy()
    obs = ds.get_batch(torch.arange(3))["obs"]
    out = policy.eval().predict_action(obs, generator=torch.Generator().manual_seed(0))
    assert out["action"].shape == (3, 8, 12) and out["action_pred"].shape == (3, 16, 12)
    # action = the 8 steps from the last observed step on
    torch.testing.assert_close(out["action"], out["action_pred"][:, 1:9])
    lo, hi = ds.action.min(0).values, ds.action.max(0).values
    # clipped samples stay inside the training range (normalised [-1, 1])
    assert (out["action_pred"] >= lo - 1e-5).all() and (out["action_pred"] <= hi + 1e-5).all()


def test_same_generator_gives_same_actions():
    policy, ds = _policy()
    obs = ds.get_batch(torch.arange(2))["obs"]
    policy.eval()
    a = policy.predict_action(obs, generator=torch.Generator().manual_seed(7))["action"]
    b = policy.predict_action(obs, generator=torch.Generator().manual_seed(7))["action"]
    c = policy.predict_action(obs, generator=torch.Generator().manual_seed(8))["action"]
    torch.testing.assert_close(a, b)
    assert not torch.allclose(a, c)


@pytest.mark.parametrize("obs", ["rgb_ft", "rgb"])
def test_image_variants_train_and_predict(obs):
    policy, ds = _policy(obs, image_hw=32)
    batch = ds.get_batch(torch.arange(4))
    loss = policy.compute_loss(batch)
    loss.backward()
    assert torch.isfinite(loss)
    assert policy.obs_encoder.resnet.stem[0].weight.grad.abs().sum() > 0
    out = policy.eval().predict_action(batch["obs"])
    assert out["action"].shape == (4, 8, 12)


def test_missing_image_raises_config_error():
    policy, ds = _policy("rgb_ft", image_hw=32)
    obs = {"state": ds.get_batch(torch.arange(1))["obs"]["state"]}
    with pytest.raises(ConfigError, match="observes images"):
        policy.eval().predict_action(obs)
