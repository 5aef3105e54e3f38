"""Diffusion Policy's `ConditionalUnet1D`: a temporal U-Net with FiLM conditioning.

Input: a noisy action sequence `(B, T, Da)`, the diffusion step `k`, and a global
condition `(B, Dg)` (the flattened features of the observation steps). Every residual
block gets a per-channel scale and bias,

    film = Linear(cat(Mish(step_emb(k)), Mish(global_cond))),   h <- scale * h + bias,

where `step_emb` is a 128-d sinusoidal embedding followed by an MLP. The linear maps
of all blocks are stored as one matrix: the film parameters of all blocks come from
one matmul, and because the map is linear the step part and the condition part can
be computed separately (`film_step`, `film_cond`) and summed. Inference uses that to
encode the observation once and precompute the step part for every DDIM step, and
`denoiser()` to set up the layers once for all steps.
Parameters and outputs match the reference layout (down/up sampling, skip pattern);
the convolutions run as GEMMs on CPU (`gemm_conv`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import cast

import torch
import torch.nn.functional as F
from torch import nn

from dexforce_core.learn.gemm_conv import GemmConv1d, GemmConvTranspose1d, Kernel


class SinusoidalPosEmb(nn.Module):
    """Step `k` `(B,)` -> `(B, dim)`: `[sin(k w_i), cos(k w_i)]`, `w_i = 10000^(-i/(dim/2-1))`."""

    freqs: torch.Tensor

    def __init__(self, dim: int) -> None:
        super().__init__()
        half = dim // 2
        freqs = torch.exp(torch.arange(half) * (-math.log(10000.0) / (half - 1)))
        self.register_buffer("freqs", freqs, persistent=False)

    def forward(self, k: torch.Tensor) -> torch.Tensor:
        arg = k.float()[:, None] * self.freqs[None, :]
        return torch.cat([arg.sin(), arg.cos()], dim=-1)


class Conv1dBlock(nn.Module):
    """Conv1d -> GroupNorm -> Mish, length preserving: `(B, C_in, T)` -> `(B, C_out, T)`."""

    def __init__(self, c_in: int, c_out: int, kernel_size: int, n_groups: int) -> None:
        super().__init__()
        self.conv = GemmConv1d(c_in, c_out, kernel_size, padding=kernel_size // 2)
        self.norm = nn.GroupNorm(n_groups, c_out)

    def kernel(self) -> Kernel:
        conv, norm = self.conv.kernel(), self.norm
        groups, weight, bias, eps = norm.num_groups, norm.weight, norm.bias, norm.eps
        return lambda x: F.mish(F.group_norm(conv(x), groups, weight, bias, eps))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.kernel()(x)


FilmKernel = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


class ResBlock1d(nn.Module):
    """Two Conv1dBlocks with FiLM between them and a 1x1 residual when channels change.

    `x (B, C_in, T)`, `film (B, 2 C_out)` = [scale, bias] -> `(B, C_out, T)`.
    """

    def __init__(self, c_in: int, c_out: int, kernel_size: int, n_groups: int) -> None:
        super().__init__()
        self.block1 = Conv1dBlock(c_in, c_out, kernel_size, n_groups)
        self.block2 = Conv1dBlock(c_out, c_out, kernel_size, n_groups)
        self.residual = GemmConv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()
        self.film_dim = 2 * c_out

    def kernel(self) -> FilmKernel:
        block1, block2 = self.block1.kernel(), self.block2.kernel()
        residual = self.residual.kernel() if isinstance(self.residual, GemmConv1d) else None

        def res_block(x: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
            scale, bias = film.unsqueeze(-1).chunk(2, dim=1)
            h = block2(torch.addcmul(bias, scale, block1(x)))
            return h + (x if residual is None else residual(x))

        return res_block

    def forward(self, x: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
        return self.kernel()(x, film)


class ConditionalUnet1D(nn.Module):
    """`(B, T, Da)`, step `(B,)`, cond `(B, Dg)` -> predicted noise `(B, T, Da)`.

    T must be divisible by `2 ** (len(down_dims) - 1)` (16 works for 3 levels).
    """

    def __init__(
        self,
        input_dim: int,
        global_cond_dim: int,
        down_dims: Sequence[int] = (256, 512, 1024),
        kernel_size: int = 5,
        n_groups: int = 8,
        step_embed_dim: int = 128,
    ) -> None:
        super().__init__()
        e = step_embed_dim
        self.step_encoder = nn.Sequential(
            SinusoidalPosEmb(e), nn.Linear(e, 4 * e), nn.Mish(), nn.Linear(4 * e, e)
        )
        dims = [input_dim, *down_dims]
        pairs = list(zip(dims[:-1], dims[1:], strict=True))
        self.downs = nn.ModuleList()
        self.down_samples = nn.ModuleList()
        for i, (c_in, c_out) in enumerate(pairs):
            self.downs.append(self._pair(c_in, c_out, kernel_size, n_groups))
            last = i == len(pairs) - 1
            self.down_samples.append(nn.Identity() if last else GemmConv1d(c_out, c_out, 3, 2, 1))
        mid = down_dims[-1]
        self.mids = self._pair(mid, mid, kernel_size, n_groups)
        self.ups = nn.ModuleList()
        self.up_samples = nn.ModuleList()
        for c_in, c_out in reversed(pairs[1:]):
            self.ups.append(self._pair(2 * c_out, c_in, kernel_size, n_groups))
            self.up_samples.append(GemmConvTranspose1d(c_in, c_in, 4, 2, 1))
        self.final = nn.Sequential(
            Conv1dBlock(down_dims[0], down_dims[0], kernel_size, n_groups),
            GemmConv1d(down_dims[0], input_dim, 1),
        )
        blocks = [b for pair in (*self.downs, self.mids, *self.ups) for b in pair]
        self._film_sizes = [b.film_dim for b in blocks]
        self.step_embed_dim = e
        self.film = nn.Linear(e + global_cond_dim, sum(self._film_sizes))

    @staticmethod
    def _pair(c_in: int, c_out: int, kernel_size: int, n_groups: int) -> nn.ModuleList:
        return nn.ModuleList(
            [
                ResBlock1d(c_in, c_out, kernel_size, n_groups),
                ResBlock1d(c_out, c_out, kernel_size, n_groups),
            ]
        )

    def film_step(self, k: torch.Tensor) -> torch.Tensor:
        """Step part of all FiLM parameters, `(S,)` -> `(S, F)` (no bias)."""
        weight = self.film.weight[:, : self.step_embed_dim]
        return F.linear(F.mish(self.step_encoder(k)), weight)

    def film_cond(self, global_cond: torch.Tensor) -> torch.Tensor:
        """Condition part of all FiLM parameters plus the bias, `(B, Dg)` -> `(B, F)`."""
        weight = self.film.weight[:, self.step_embed_dim :]
        return F.linear(F.mish(global_cond), weight, self.film.bias)

    def forward(
        self, sample: torch.Tensor, k: torch.Tensor, global_cond: torch.Tensor
    ) -> torch.Tensor:
        """Predict the noise in `sample (B, T, Da)` at steps `k (B,)` given `(B, Dg)`."""
        cond = torch.cat([F.mish(self.step_encoder(k)), F.mish(global_cond)], dim=-1)
        return self.denoise(sample, self.film(cond))

    def denoise(self, sample: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
        """U-Net pass with precomputed FiLM parameters `film (B, F)`; `(B, T, Da)` out."""
        return self.denoiser()(sample, film)

    def denoiser(self) -> FilmKernel:
        """`denoise` as a closure with every layer's kernel built once (see `gemm_conv`).

        Build it under the grad mode it will run in; a sampler builds it per call and
        reuses it for all its steps.
        """
        downs = [[b.kernel() for b in cast(list[ResBlock1d], pair)] for pair in self.downs]
        down_samples = [_kernel_or_none(m) for m in self.down_samples]
        mids = [b.kernel() for b in cast(list[ResBlock1d], self.mids)]
        ups = [[b.kernel() for b in cast(list[ResBlock1d], pair)] for pair in self.ups]
        up_samples = [cast(GemmConvTranspose1d, m).kernel() for m in self.up_samples]
        final_block = cast(Conv1dBlock, self.final[0]).kernel()
        final_conv = cast(GemmConv1d, self.final[1]).kernel()
        sizes = self._film_sizes

        def denoise(sample: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
            films = iter(film.split(sizes, dim=1))
            x = sample.transpose(1, 2)
            skips = []
            for pair, down in zip(downs, down_samples, strict=True):
                for block in pair:
                    x = block(x, next(films))
                skips.append(x)
                x = x if down is None else down(x)
            for block in mids:
                x = block(x, next(films))
            for pair, up in zip(ups, up_samples, strict=True):
                x = torch.cat([x, skips.pop()], dim=1)
                for block in pair:
                    x = block(x, next(films))
                x = up(x)
            return final_conv(final_block(x)).transpose(1, 2)

        return denoise


def _kernel_or_none(module: nn.Module) -> Kernel | None:
    return module.kernel() if isinstance(module, GemmConv1d) else None
