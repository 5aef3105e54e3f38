"""Training loop for the diffusion policy: AdamW, warm-up + cosine LR, EMA, checkpoints.

The learning rate at optimisation step s (0-based) of S total steps is

    lr(s) = lr * s / W                                         for s < W (warm-up),
    lr(s) = lr * 0.5 (1 + cos(pi * min(1, (s - W) / (S - W))))  after,

diffusers' `get_cosine_schedule_with_warmup`. It is a pure function of the global step,
so a resumed run continues the schedule exactly. Each epoch reseeds the shuffling with
`(seed, epoch)` and the noise with `(seed, epoch, rank)`, so stopping at an epoch
boundary and resuming gives the same weights as an uninterrupted run on the same
device. Under torchrun the same loop runs data-parallel (`learn.distributed`).

On CUDA the image encoder runs channels_last, and `precision="bf16"` runs the loss
under bf16 autocast (weights and optimiser stay fp32).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import torch
from torch import nn

from dexforce_core.errors import ConfigError
from dexforce_core.learn import checkpoint as ckpt
from dexforce_core.learn import metrics as run_metrics
from dexforce_core.learn.dataset import DatasetCfg, EpisodeDataset
from dexforce_core.learn.distributed import (
    PRECISIONS,
    Dist,
    noise_seed,
    rank_batch,
    step_summary,
    wrap,
)
from dexforce_core.learn.ema import Ema
from dexforce_core.learn.features import Episode
from dexforce_core.learn.normalizer import MinMaxNormalizer
from dexforce_core.learn.policy import DiffusionPolicy, DiffusionPolicyCfg
from dexforce_core.validate import check_int, choice, finite_float

log = logging.getLogger(__name__)
Progress = Callable[[dict], None]


@dataclass(frozen=True)
class TrainCfg:
    """Optimisation settings; `device` "auto" picks CUDA when available, else the CPU."""

    epochs: int = 100
    batch_size: int = 64
    lr: float = 1e-4
    betas: tuple[float, float] = (0.95, 0.999)
    weight_decay: float = 1e-6
    warmup_steps: int = 500
    checkpoint_every: int = 10
    seed: int = 0
    device: str = "auto"
    num_threads: int | None = None
    progress_every_s: float = 1.0
    precision: str = "fp32"

    def __post_init__(self) -> None:
        check_int("epochs", self.epochs, lo=1)
        check_int("batch_size", self.batch_size, lo=1)
        finite_float("lr", self.lr, lo=0.0)
        if not isinstance(self.betas, tuple) or len(self.betas) != 2:
            raise ConfigError(f"betas must be a pair (beta1, beta2), got {self.betas!r}")
        for beta in self.betas:
            finite_float("beta", beta, lo=0.0, hi=0.999999)
        finite_float("weight_decay", self.weight_decay, lo=0.0)
        check_int("warmup_steps", self.warmup_steps, lo=0)
        check_int("checkpoint_every", self.checkpoint_every, lo=1)
        check_int("seed", self.seed, lo=0)
        if self.device not in ("auto", "cpu", "cuda") and not self.device.startswith("cuda:"):
            raise ConfigError(f"unknown device {self.device!r}; allowed: auto, cpu, cuda, cuda:N")
        if self.num_threads is not None:
            check_int("num_threads", self.num_threads, lo=1)
        finite_float("progress_every_s", self.progress_every_s, lo=0.0)
        choice("precision", self.precision, PRECISIONS)

    def resolve_device(self, local_rank: int = 0) -> torch.device:
        """The device; a rank of a multi-GPU run gets GPU `local_rank` for "auto"/"cuda"."""
        name = self.device
        if name == "auto":
            name = "cuda" if torch.cuda.is_available() else "cpu"
        if name.startswith("cuda") and not torch.cuda.is_available():
            raise ConfigError(f"device {self.device!r} asked for, but CUDA is not available")
        return torch.device("cuda", local_rank) if name == "cuda" else torch.device(name)


def lr_at(step: int, cfg: TrainCfg, total_steps: int) -> float:
    """Learning rate of optimisation step `step` (see the module docstring)."""
    if step < cfg.warmup_steps:
        return cfg.lr * step / max(1, cfg.warmup_steps)
    progress = (step - cfg.warmup_steps) / max(1, total_steps - cfg.warmup_steps)
    return cfg.lr * 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))


def make_optimizer(policy: DiffusionPolicy, cfg: TrainCfg) -> torch.optim.AdamW:
    """AdamW over all policy parameters (fused kernel: one pass over the weights)."""
    return torch.optim.AdamW(
        policy.parameters(), cfg.lr, betas=cfg.betas, weight_decay=cfg.weight_decay, fused=True
    )


def train_step(
    policy: DiffusionPolicy,
    optimizer: torch.optim.Optimizer,
    ema: Ema,
    batch: dict,
    model: nn.Module | None = None,
    weight: float = 1.0,
) -> float:
    """One optimisation step on `batch` (then the EMA update); returns the loss.

    `model(batch)` gives the loss when given (the DDP-wrapped `LossModule`, whose
    forward arms the gradient sync), else `policy.compute_loss`; the backward pass
    uses the loss times `weight` (a rank's share of the global batch)."""
    loss = model(batch) if model is not None else policy.compute_loss(batch)
    optimizer.zero_grad(set_to_none=True)
    (loss * weight if weight != 1.0 else loss).backward()
    optimizer.step()
    ema.step(policy)
    return loss.item()


@dataclass
class TrainResult:
    """Where the run is: directory, epochs and optimisation steps done, per-epoch losses."""

    directory: Path
    epoch: int
    step: int
    losses: list[float] = field(default_factory=list)
    stopped: bool = False


@dataclass
class _Run:
    policy: DiffusionPolicy
    ema: Ema
    optimizer: torch.optim.Optimizer
    dataset: EpisodeDataset
    cfg: TrainCfg
    device: torch.device
    directory: Path
    configs: dict
    total_steps: int
    model: nn.Module
    dist: Dist
    epoch: int = 0
    step: int = 0
    history: list[dict] = field(default_factory=list)
    started: float = field(default_factory=time.monotonic)
    steps_this_run: int = 0


def train(
    data: Sequence[Episode] | EpisodeDataset,
    policy_cfg: DiffusionPolicyCfg,
    dataset_cfg: DatasetCfg | None,
    train_cfg: TrainCfg,
    out_dir: str | Path,
    progress: Progress | None = None,
    resume: bool = False,
    should_stop: Callable[[], bool] | None = None,
) -> TrainResult:
    """Train a policy on `data` (episodes, or a built dataset) and checkpoint into `out_dir`.

    Writes `config.json`, `model.safetensors`, `metrics.json` and `loss.png` every
    `checkpoint_every` epochs, at the end, and when `should_stop()` turns true (checked
    after every step; an epoch interrupted before its last step is redone on resume,
    from the weights and step count reached). `progress`
    receives `dict(epoch, step, loss, eta_s, fraction)` at most every
    `progress_every_s` and at each epoch's end. With `resume`, training continues from
    the checkpoint in `out_dir` (weights, EMA, optimiser, LR schedule, epoch count);
    without it, an existing checkpoint there is an error.
    """
    run = _setup(data, policy_cfg, dataset_cfg, train_cfg, Path(out_dir), resume)
    stopped = False
    while run.epoch < train_cfg.epochs and not stopped:
        stopped = _run_epoch(run, progress, should_stop)
        last = run.epoch == train_cfg.epochs
        if run.dist.main and (stopped or last or run.epoch % train_cfg.checkpoint_every == 0):
            _save(run)
    losses = [row["loss"] for row in run.history]
    return TrainResult(run.directory, run.epoch, run.step, losses, stopped)


def _setup(
    data: Sequence[Episode] | EpisodeDataset,
    policy_cfg: DiffusionPolicyCfg,
    dataset_cfg: DatasetCfg | None,
    cfg: TrainCfg,
    directory: Path,
    resume: bool,
) -> _Run:
    if not isinstance(cfg, TrainCfg):
        raise ConfigError(f"train_cfg must be a TrainCfg, got {type(cfg).__name__}")
    if cfg.num_threads is not None:
        torch.set_num_threads(cfg.num_threads)
    if isinstance(data, EpisodeDataset):
        dataset = data
    elif dataset_cfg is None:
        raise ConfigError("dataset_cfg is needed to build a dataset from episodes")
    else:
        dataset = EpisodeDataset(data, dataset_cfg)
    if dataset_cfg is not None and dataset.cfg != dataset_cfg:
        raise ConfigError("dataset_cfg differs from the config the dataset was built with")
    _check_policy_fits(policy_cfg, dataset)
    has_checkpoint = (directory / ckpt.WEIGHTS_FILE).exists()
    if has_checkpoint and not resume:
        raise ConfigError(f"{directory} already holds a checkpoint; resume it or pick a new dir")
    dist = Dist.current()
    device = cfg.resolve_device(dist.local_rank)
    torch.manual_seed(cfg.seed)
    normalizer = MinMaxNormalizer.fit(dataset.normalizer_data())
    policy = DiffusionPolicy(policy_cfg, normalizer).to(device).use_channels_last()
    optimizer = make_optimizer(policy, cfg)
    steps_per_epoch = math.ceil(len(dataset) / cfg.batch_size)
    run = _Run(
        policy, Ema(policy), optimizer, dataset, cfg, device, directory,
        configs={"dataset": dataset.cfg, "train": cfg},
        total_steps=steps_per_epoch * cfg.epochs,
        model=wrap(policy, dist, device, cfg.precision), dist=dist,
    )  # fmt: skip
    if resume and has_checkpoint:
        run.epoch, run.step = ckpt.restore_training(directory, policy, run.ema, optimizer)
        run.history = run_metrics.read_history(directory)[: run.epoch]
        log.info("resuming %s at epoch %d, step %d", directory, run.epoch, run.step)
    log.info(
        "training %d windows on %s (rank %d of %d): %d epochs x %d steps", len(dataset), device,
        dist.rank, dist.world, cfg.epochs, steps_per_epoch,
    )  # fmt: skip
    return run


def _check_policy_fits(cfg: DiffusionPolicyCfg, dataset: EpisodeDataset) -> None:
    expected = {
        "state_dim": dataset.state_dim,
        "action_dim": dataset.action_dim,
        "image_shape": dataset.image_shape,
        "horizon": dataset.cfg.horizon,
        "n_obs_steps": dataset.cfg.n_obs_steps,
        "n_action_steps": dataset.cfg.n_action_steps,
    }
    wrong = {k: v for k, v in expected.items() if getattr(cfg, k) != v}
    if wrong:
        got = {k: getattr(cfg, k) for k in wrong}
        raise ConfigError(f"policy config does not fit the dataset: has {got}, needs {wrong}")


def _run_epoch(
    run: _Run, progress: Progress | None, should_stop: Callable[[], bool] | None
) -> bool:
    """One pass over the shuffled windows; returns True if `should_stop` asked to stop
    (on any rank)."""
    cfg, policy, dist = run.cfg, run.policy, run.dist
    torch.manual_seed(cfg.seed * 1_000_003 + run.epoch)
    order = torch.randperm(len(run.dataset))  # the same on every rank
    torch.manual_seed(noise_seed(cfg.seed, run.epoch, dist.rank))
    policy.train()
    t0, last_report, total, count, stop = time.monotonic(), 0.0, 0.0, 0, False
    for start in range(0, len(order), cfg.batch_size):
        mine, weight = rank_batch(order[start : start + cfg.batch_size], dist)
        batch = _to(run.dataset.get_batch(mine), run.device)
        for group in run.optimizer.param_groups:
            group["lr"] = lr_at(run.step, cfg, run.total_steps)
        loss = train_step(policy, run.optimizer, run.ema, batch, run.model, weight)
        asked = should_stop is not None and should_stop()
        loss, stop = step_summary(loss, weight, asked, dist, run.device)
        run.step += 1
        run.steps_this_run += 1
        total, count = total + loss, count + 1
        if stop and start + cfg.batch_size < len(order):
            return True  # mid-epoch: the epoch is not counted and is redone on resume
        now = time.monotonic()
        if progress is not None and dist.main and now - last_report >= cfg.progress_every_s:
            last_report = now
            progress(_progress(run, run.epoch + 1, total / count))
    run.epoch += 1
    run.history.append(
        {"epoch": run.epoch, "loss": total / count, "lr": run.optimizer.param_groups[0]["lr"],
         "seconds": time.monotonic() - t0}
    )  # fmt: skip
    log.info("epoch %d/%d loss %.5f", run.epoch, cfg.epochs, total / count)
    if progress is not None and dist.main:
        progress(_progress(run, run.epoch, total / count))
    return stop


def _progress(run: _Run, epoch: int, loss: float) -> dict:
    """`epoch` is the 1-based epoch in progress (or just finished)."""
    elapsed = time.monotonic() - run.started
    remaining = max(0, run.total_steps - run.step)
    eta = elapsed / max(1, run.steps_this_run) * remaining
    return {
        "epoch": epoch,
        "step": run.step,
        "loss": loss,
        "eta_s": eta,
        "fraction": min(1.0, run.step / max(1, run.total_steps)),
    }


def _to(batch: dict, device: torch.device) -> dict:
    if device.type == "cpu":
        return batch
    obs = {k: v.pin_memory().to(device, non_blocking=True) for k, v in batch["obs"].items()}
    return {"obs": obs, "action": batch["action"].to(device, non_blocking=True)}


def _save(run: _Run) -> None:
    last = run.history[-1] if run.history else {}
    metrics = {"train_loss": last.get("loss"), "epochs_done": run.epoch}
    ckpt.save_checkpoint(
        run.directory, run.policy, ema=run.ema, optimizer=run.optimizer, configs=run.configs,
        epoch=run.epoch, step=run.step, metrics=metrics,
    )  # fmt: skip
    run_metrics.write_history(run.directory, run.history)
