import json
import math

import pytest
import torch
from diffusers.optimization import get_cosine_schedule_with_warmup

from dexforce_core.errors import ConfigError
from dexforce_core.learn import (
    DatasetCfg,
    DiffusionPolicyCfg,
    Ema,
    EpisodeDataset,
    TrainCfg,
    load_policy,
    lr_at,
    train,
)
from dexforce_core.learn.checkpoint import read_tensors

from .episodes import smooth_episode


@pytest.fixture(scope="module")
def dataset():
    # 2 episodes x 40 frames at 10 Hz -> 66 windows -> 3 steps per epoch at batch 32
    return EpisodeDataset([smooth_episode(seed=0), smooth_episode(seed=1)], DatasetCfg())


def _cfgs(dataset, **train):
    policy_cfg = DiffusionPolicyCfg.tiny(dataset.state_dim, dataset.action_dim)
    return policy_cfg, TrainCfg(**{"batch_size": 32, "warmup_steps": 2, "lr": 1e-3, **train})


def test_lr_schedule_matches_diffusers_cosine_with_warmup():
    cfg = TrainCfg(lr=1e-4, warmup_steps=500)
    opt = torch.optim.SGD([torch.nn.Parameter(torch.zeros(1))], lr=1e-4)
    ref = get_cosine_schedule_with_warmup(opt, num_warmup_steps=500, num_training_steps=5000)
    for step in range(5000):
        if step % 97 == 0:
            assert lr_at(step, cfg, 5000) == pytest.approx(
                opt.param_groups[0]["lr"], rel=1e-9, abs=1e-15
            )
        opt.step()
        ref.step()
    assert lr_at(6000, cfg, 5000) == 0.0  # stays at the end of the cosine


def test_ema_decay_follows_the_power_schedule():
    ema = Ema(torch.nn.Linear(2, 2))
    assert ema.decay(0) == 0.0 and ema.decay(1) == 0.0
    assert ema.decay(2) == pytest.approx(1 - 2**-0.75)
    assert ema.decay(10_001) == pytest.approx(0.999)
    assert ema.decay(10**9) == 0.9999


def test_train_writes_checkpoint_metrics_plot_and_reports_progress(dataset, tmp_path):
    policy_cfg, train_cfg = _cfgs(dataset, epochs=2, checkpoint_every=1)
    reports = []
    result = train(dataset, policy_cfg, dataset.cfg, train_cfg, tmp_path, progress=reports.append)
    assert (result.epoch, result.step, result.stopped) == (2, 6, False)
    names = {p.name for p in tmp_path.iterdir()}
    assert {"config.json", "model.safetensors", "metrics.json", "loss.png"} <= names
    rows = json.loads((tmp_path / "metrics.json").read_text())["epochs"]
    assert [r["epoch"] for r in rows] == [1, 2] and all(math.isfinite(r["loss"]) for r in rows)
    assert (
        reports[-1]["fraction"] == 1.0 and reports[-1]["epoch"] == 2 and reports[-1]["eta_s"] == 0
    )
    assert set(reports[0]) == {"epoch", "step", "loss", "eta_s", "fraction"}
    assert load_policy(tmp_path).cfg == policy_cfg


def test_resume_continues_step_count_and_lr_schedule(dataset, tmp_path):
    policy_cfg, full_cfg = _cfgs(dataset, epochs=3)
    straight = train(dataset, policy_cfg, None, full_cfg, tmp_path / "straight")
    stop_after = {"calls": 0}

    def stop_at_epoch_boundary() -> bool:
        stop_after["calls"] += 1
        return stop_after["calls"] == 6  # after step 6 = end of epoch 2

    first = train(
        dataset,
        policy_cfg,
        None,
        full_cfg,
        tmp_path / "resumed",
        should_stop=stop_at_epoch_boundary,
    )
    assert first.stopped and first.step == 6
    resumed = train(dataset, policy_cfg, None, full_cfg, tmp_path / "resumed", resume=True)
    assert (resumed.epoch, resumed.step) == (straight.epoch, straight.step) == (3, 9)
    a, meta_a = read_tensors(tmp_path / "straight")
    b, meta_b = read_tensors(tmp_path / "resumed")
    lr = json.loads(meta_b["optimizer_param_groups"])[0]["lr"]
    assert lr == pytest.approx(lr_at(8, full_cfg, 9))  # the last step's lr of the same schedule
    assert meta_a == meta_b
    for key in a:
        torch.testing.assert_close(b[key], a[key], msg=key)


def test_existing_checkpoint_without_resume_and_mismatched_cfgs_raise(dataset, tmp_path):
    policy_cfg, train_cfg = _cfgs(dataset, epochs=1)
    train(dataset, policy_cfg, None, train_cfg, tmp_path)
    with pytest.raises(ConfigError, match="already holds a checkpoint"):
        train(dataset, policy_cfg, None, train_cfg, tmp_path)
    wrong = DiffusionPolicyCfg.tiny(dataset.state_dim + 1, dataset.action_dim)
    with pytest.raises(ConfigError, match="does not fit the dataset.*state_dim"):
        train(dataset, wrong, None, train_cfg, tmp_path / "other")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"epochs": 0}, "epochs"),
        ({"lr": -1.0}, "lr"),
        ({"betas": (0.9,)}, "betas"),
        ({"device": "tpu"}, "allowed: auto, cpu, cuda, cuda:N"),
        ({"num_threads": 0}, "num_threads"),
    ],
)
def test_invalid_train_cfg_raises_config_error(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        TrainCfg(**kwargs)
