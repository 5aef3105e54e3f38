"""Exponential moving average of a model's weights (Diffusion Policy's `EMAModel`).

At optimisation step n (counted from 0) the decay is

    decay(n) = 0 if n <= 1 else clip(1 - (1 + (n - 1) / inv_gamma) ** -power, min_value, max_value)

and every trainable parameter is updated `ema <- decay ema + (1 - decay) param`; frozen
parameters and buffers (e.g. the normaliser) are copied. Defaults: power 0.75,
inv_gamma 1, max 0.9999, which reach decay 0.999 after ~10k steps.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class EmaCfg:
    power: float = 0.75
    inv_gamma: float = 1.0
    min_value: float = 0.0
    max_value: float = 0.9999
    update_after_step: int = 0


class Ema:
    """Holds `averaged` (a deep copy of the model) and the optimisation step counter."""

    def __init__(self, model: nn.Module, cfg: EmaCfg = EmaCfg()) -> None:
        self.cfg = cfg
        self.averaged = copy.deepcopy(model).eval().requires_grad_(False)
        self.optimization_step = 0

    def decay(self, optimization_step: int) -> float:
        """Decay used at `optimization_step` (see the module docstring)."""
        step = max(0, optimization_step - self.cfg.update_after_step - 1)
        if step <= 0:
            return 0.0
        value = 1 - (1 + step / self.cfg.inv_gamma) ** -self.cfg.power
        return max(self.cfg.min_value, min(value, self.cfg.max_value))

    @torch.no_grad()
    def step(self, model: nn.Module) -> None:
        """Blend `model`'s current weights into the average and advance the counter."""
        decay = self.decay(self.optimization_step)
        ema_params: list[torch.Tensor] = []
        params: list[torch.Tensor] = []
        for ema_p, p in zip(self.averaged.parameters(), model.parameters(), strict=True):
            if p.requires_grad:
                ema_params.append(ema_p)
                params.append(p.detach())
            else:
                ema_p.copy_(p)
        if ema_params:
            # lerp: ema + (1 - decay) (p - ema) = decay ema + (1 - decay) p, fused over tensors.
            torch._foreach_lerp_(ema_params, params, 1.0 - decay)
        for ema_b, b in zip(self.averaged.buffers(), model.buffers(), strict=True):
            ema_b.copy_(b)
        self.optimization_step += 1
