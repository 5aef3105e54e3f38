"""1-D convolutions written as one matrix product each (im2col), for CPU speed.

On this project's CPUs oneDNN's conv1d backward is several times slower than MKL's
GEMM for the U-Net's short sequences (L = 4..16, up to 2048 channels), and its batch-1
forward reads large weights at a third of the bandwidth. So, on CPU,

    y[b, o, l] = bias[o] + sum_{c, j} W[o, c, j] x_pad[b, c, s l + j]

is computed as `W.view(O, C k) @ cols.T` with `cols (B Lout, C k)` gathered by
`unfold`. Without autograd, layers with fewer than `SMALL_WEIGHT` weights keep
PyTorch's kernel, which has less fixed cost. The modules subclass `nn.Conv1d` /
`nn.ConvTranspose1d`, so parameters, initialisation and state-dict keys are PyTorch's;
on CUDA they call cuDNN as usual.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

SMALL_WEIGHT = 50_000  # measured crossover at batch 1 (64x64x5 faster in oneDNN, 128x128x5 not)


def _gemm(weight_2d: torch.Tensor, bias: torch.Tensor | None, cols: torch.Tensor) -> torch.Tensor:
    """`(O, K) @ cols.T` + bias with `cols (N, K)` -> `(O, N)` (MKL's fastest orientation here)."""
    if bias is None:
        return torch.mm(weight_2d, cols.t())
    return torch.addmm(bias[:, None], weight_2d, cols.t())


def _stock(x: torch.Tensor, weight: torch.Tensor) -> bool:
    """Whether PyTorch's own kernel is the better choice for this call."""
    return x.is_cuda or (not torch.is_grad_enabled() and weight.numel() < SMALL_WEIGHT)


class GemmConv1d(nn.Conv1d):
    """`nn.Conv1d` as one GEMM on CPU: `(B, C, L)` -> `(B, O, Lout)`.

    Groups, dilation and non-zero padding modes fall back to PyTorch's kernel.
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        padding = self.padding
        plain = self.groups == 1 and self.dilation == (1,) and self.padding_mode == "zeros"
        if isinstance(padding, str) or not plain or _stock(x, self.weight):
            return super().forward(x)
        b, c, _ = x.shape
        (k,), (s,), (p,) = self.kernel_size, self.stride, padding
        xp = F.pad(x, (p, p)) if p else x
        cols = xp.unfold(2, k, s)  # (B, C, Lout, k)
        l_out = cols.shape[2]
        cols = cols.permute(0, 2, 1, 3).reshape(b * l_out, c * k)
        y = _gemm(self.weight.view(self.out_channels, -1), self.bias, cols)
        return y.view(self.out_channels, b, l_out).transpose(0, 1)


class GemmConvTranspose1d(nn.ConvTranspose1d):
    """`nn.ConvTranspose1d(C, O, 4, stride 2, padding 1)` (the U-Net's 2x upsampling) on CPU.

    Output `y[2m + p]` sums `x[i] W[:, :, j]` over `2 i + j - 1 = 2m + p`, i.e.
    `y[2m] = x[m] W1 + x[m-1] W3` and `y[2m+1] = x[m+1] W0 + x[m] W2`: one GEMM over
    the windows `(x[m-1], x[m], x[m+1])` with a `(2 O, 3 C)` weight. `(B, C, L)` -> `(B, O, 2L)`.
    """

    _cache: tuple[tuple, torch.Tensor] | None = None

    def forward(self, x: torch.Tensor, output_size: list[int] | None = None) -> torch.Tensor:
        layout = (self.kernel_size, self.stride, self.padding, self.output_padding, self.groups)
        standard = layout == ((4,), (2,), (1,), (0,), 1) and output_size is None
        if not standard or _stock(x, self.weight):
            return super().forward(x, output_size)
        b, c, length = x.shape
        o = self.out_channels
        cols = F.pad(x, (1, 1)).unfold(2, 3, 1).permute(0, 2, 1, 3).reshape(b * length, c * 3)
        bias = None if self.bias is None else self.bias.repeat(2)
        y = _gemm(self._polyphase_weight(), bias, cols).view(2, o, b, length)
        return y.permute(2, 1, 3, 0).reshape(b, o, 2 * length)

    def _polyphase_weight(self) -> torch.Tensor:
        """The `(2 O, 3 C)` weight; kept between calls without autograd until W changes."""
        w = self.weight  # (C, O, 4)
        key = (w.data_ptr(), w._version, w.dtype, w.device)
        if not torch.is_grad_enabled() and self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        zero = torch.zeros_like(w[:, :, 0])
        even = torch.stack([w[:, :, 3], w[:, :, 1], zero], dim=-1)
        odd = torch.stack([zero, w[:, :, 2], w[:, :, 0]], dim=-1)
        w_big = torch.cat([even, odd], dim=1).permute(1, 0, 2).reshape(2 * self.out_channels, -1)
        if not torch.is_grad_enabled():
            self._cache = (key, w_big)
        return w_big
