"""Data-parallel training with torch.distributed (DDP): what `train` does on several ranks.

One process per GPU (NCCL) or per CPU slot (gloo), started by torchrun
(`dexforce_core.learn.launch`). The contract, checked numerically by
tests/learn/test_ddp.py against one process that averages the ranks' gradients:

- The loss goes through the DDP-wrapped module's forward (`LossModule`): DDP arms its
  gradient all-reduce in that forward, so a loss from `policy.compute_loss` on the
  inner module would train each rank on its own shard, silently.
- Every rank draws the same permutation of windows from (seed, epoch) and takes its
  contiguous slice of every global batch (`rank_batch`), so the step count and the LR
  schedule are those of one process. A rank's loss is weighted by `n_rank * world /
  n_batch`, so DDP's mean over ranks is the mean over the global batch; a rank left
  without a window (a last batch smaller than the world) runs one at weight 0.
- Noise (DDPM noise and steps, image crops) is seeded by (seed, epoch, rank).
- The stop flag and the loss are all-reduced every step (`step_summary`): every rank
  stops at the same step, none waits in a collective the others skipped.
- Only rank 0 writes checkpoints and reports; every rank restores weights and
  optimiser state on resume.
"""

from __future__ import annotations

import os
from contextlib import nullcontext
from dataclasses import dataclass

import torch
import torch.distributed as tdist
from torch import nn

from dexforce_core.learn.policy import DiffusionPolicy
from dexforce_core.validate import choice

PRECISIONS = ("fp32", "bf16")


@dataclass(frozen=True)
class Dist:
    """This process's place in the process group: rank, world size, local rank."""

    rank: int = 0
    world: int = 1
    local_rank: int = 0

    @property
    def main(self) -> bool:
        return self.rank == 0

    @classmethod
    def current(cls) -> Dist:
        """The initialised process group's view, or a world of one."""
        if not (tdist.is_available() and tdist.is_initialized()):
            return cls()
        rank = tdist.get_rank()
        return cls(rank, tdist.get_world_size(), int(os.environ.get("LOCAL_RANK", rank)))


def backend_for(device: torch.device) -> str:
    """NCCL between GPUs, gloo between CPU processes."""
    return "nccl" if device.type == "cuda" else "gloo"


def noise_seed(seed: int, epoch: int, rank: int) -> int:
    """The seed of a rank's noise in an epoch; distinct from the permutation's seed."""
    return ((seed * 1_000_003 + epoch) * 65_537 + rank + 1) % (2**63)


def rank_batch(batch: torch.Tensor, dist: Dist) -> tuple[torch.Tensor, float]:
    """This rank's window indices of a global batch and its loss weight (see above)."""
    if dist.world == 1:
        return batch, 1.0
    mine = torch.tensor_split(batch, dist.world)[dist.rank]
    if len(mine) == 0:
        return batch[:1], 0.0
    return mine, len(mine) * dist.world / len(batch)


def step_summary(
    loss: float, weight: float, stop: bool, dist: Dist, device: torch.device
) -> tuple[float, bool]:
    """The global batch's mean loss and whether any rank asked to stop."""
    if dist.world == 1:
        return loss, stop
    t = torch.tensor([loss * weight, float(stop)], dtype=torch.float64, device=device)
    tdist.all_reduce(t)
    return float(t[0]) / dist.world, bool(t[1] > 0)


class LossModule(nn.Module):
    """`forward(batch)` = the policy's training loss (under bf16 autocast if asked): the
    module DDP wraps, so the loss goes through the wrapper's forward."""

    def __init__(self, policy: DiffusionPolicy, precision: str = "fp32") -> None:
        super().__init__()
        self.policy = policy
        self.precision = choice("precision", precision, PRECISIONS)

    def forward(self, batch: dict) -> torch.Tensor:
        device = self.policy.unet.film.weight.device
        autocast = (
            torch.autocast(device.type, dtype=torch.bfloat16)
            if self.precision == "bf16"
            else nullcontext()
        )
        with autocast:
            return self.policy.compute_loss(batch).float()


def wrap(policy: DiffusionPolicy, dist: Dist, device: torch.device, precision: str) -> nn.Module:
    """The loss module, DDP-wrapped on more than one rank."""
    module = LossModule(policy, precision)
    if dist.world == 1:
        return module
    ids = [device.index] if device.type == "cuda" else None
    return nn.parallel.DistributedDataParallel(module, device_ids=ids)
