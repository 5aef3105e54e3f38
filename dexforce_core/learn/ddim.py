"""Deterministic DDIM sampling (eta = 0) with per-step coefficients computed once.

For epsilon prediction, step `i` with cumulative alphas `a = alpha_bar[t_i]` and
`a' = alpha_bar[t_i - 100 / S]` (1 after the last step) is

    x0 = clip((x - sqrt(1 - a) eps) / sqrt(a), -r, r),   x <- sqrt(a') x0 + sqrt(1 - a') eps,

exactly `diffusers.DDIMScheduler.step`; the coefficients come from that scheduler's
own `alphas_cumprod`, `timesteps` and `final_alpha_cumprod`, so only the arithmetic
(a handful of in-place tensor ops instead of a per-step Python round trip) is ours.
"""

from __future__ import annotations

import math

import torch
from diffusers.schedulers.scheduling_ddim import DDIMScheduler


class FusedDdim:
    """The S inference steps of a configured `DDIMScheduler`, as fused in-place updates."""

    def __init__(self, scheduler: DDIMScheduler, num_inference_steps: int) -> None:
        scheduler.set_timesteps(num_inference_steps)
        cfg = scheduler.config
        self.timesteps = scheduler.timesteps.clone()
        ratio = cfg["num_train_timesteps"] // num_inference_steps
        alpha_bar = scheduler.alphas_cumprod.double()
        final = float(scheduler.final_alpha_cumprod)
        self._coefs = []
        for t in self.timesteps.tolist():
            a = float(alpha_bar[t])
            a_prev = float(alpha_bar[t - ratio]) if t - ratio >= 0 else final
            self._coefs.append(
                (math.sqrt(1 - a), 1 / math.sqrt(a), math.sqrt(a_prev), math.sqrt(1 - a_prev))
            )
        self.clip = float(cfg["clip_sample_range"]) if cfg["clip_sample"] else None

    def __len__(self) -> int:
        return len(self._coefs)

    def step(self, i: int, x: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """Return `x` at the next (less noisy) step; `x`, `eps` `(B, T, Da)`; `x` is overwritten."""
        s_noise, inv_s_signal, s_signal_prev, s_noise_prev = self._coefs[i]
        x0 = x.sub_(eps, alpha=s_noise).mul_(inv_s_signal)
        if self.clip is not None:
            x0.clamp_(-self.clip, self.clip)
        return x0.mul_(s_signal_prev).add_(eps, alpha=s_noise_prev)
