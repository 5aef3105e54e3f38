import json

import pytest
import torch
from safetensors import safe_open

from dexforce_core.errors import ConfigError, NotFoundError
from dexforce_core.learn import (
    DatasetCfg,
    DiffusionPolicy,
    DiffusionPolicyCfg,
    Ema,
    EpisodeDataset,
    MinMaxNormalizer,
    load_policy,
    read_config,
    save_checkpoint,
)

from .episodes import smooth_episode


@pytest.fixture
def trained(tmp_path):
    """A tiny policy after two optimiser steps, with EMA, saved to tmp_path/run."""
    ds = EpisodeDataset([smooth_episode()], DatasetCfg(obs="state_contact", fingers=(0, 2)))
    cfg = DiffusionPolicyCfg.tiny(ds.state_dim, ds.action_dim)
    torch.manual_seed(0)
    policy = DiffusionPolicy(cfg, MinMaxNormalizer.fit(ds.normalizer_data()))
    ema = Ema(policy)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-3)
    for _ in range(3):
        loss = policy.compute_loss(ds.get_batch(torch.arange(8)))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        ema.step(policy)
    directory = save_checkpoint(
        tmp_path / "run", policy, ema=ema, optimizer=optimizer, configs={"dataset": ds.cfg},
        epoch=1, step=3, metrics={"train_loss": loss.item()},
    )  # fmt: skip
    return policy, ema, ds, directory


def _predict(policy, obs):
    return policy.eval().predict_action(obs, generator=torch.Generator().manual_seed(3))["action"]


def test_loaded_policy_predicts_exactly_as_saved(trained):
    policy, ema, ds, directory = trained
    obs = ds.get_batch(torch.arange(4))["obs"]
    torch.testing.assert_close(
        _predict(load_policy(directory, ema=False), obs), _predict(policy, obs), rtol=0, atol=0
    )
    torch.testing.assert_close(
        _predict(load_policy(directory), obs), _predict(ema.averaged, obs), rtol=0, atol=0
    )
    assert not torch.equal(_predict(ema.averaged, obs), _predict(policy, obs))


def test_files_are_json_and_safetensors_without_temporaries(trained):
    _, _, ds, directory = trained
    assert sorted(p.name for p in directory.iterdir()) == ["config.json", "model.safetensors"]
    config = read_config(directory)
    assert config["epoch"] == 1 and config["step"] == 3
    assert (
        DatasetCfg(**{**config["dataset"], "fingers": tuple(config["dataset"]["fingers"])})
        == ds.cfg
    )
    json.dumps(config)  # JSON all the way down
    with safe_open(str(directory / "model.safetensors"), framework="pt") as f:
        keys = set(f.keys())  # noqa: SIM118
        groups = json.loads(f.metadata()["optimizer_param_groups"])
    assert {"counters/epoch", "counters/step", "counters/ema_step"} <= keys
    assert any(k.startswith("model/normalizer.action_") for k in keys)
    assert any(k.startswith("ema/unet.") for k in keys)
    assert any(k.endswith("/exp_avg_sq") and k.startswith("optim/") for k in keys)
    assert groups[0]["lr"] == 1e-3


def test_overwriting_replaces_the_checkpoint_atomically(trained):
    policy, _, _, directory = trained
    save_checkpoint(directory, policy, epoch=2, step=9)
    assert read_config(directory)["epoch"] == 2
    assert not [p for p in directory.iterdir() if p.name.endswith(".tmp")]


def test_missing_or_corrupt_checkpoints_raise(tmp_path, trained):
    with pytest.raises(NotFoundError, match="config.json is missing"):
        load_policy(tmp_path / "nowhere")
    _, _, _, directory = trained
    (directory / "model.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(ConfigError, match="unreadable"):
        load_policy(directory)
