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

`kernel()` returns the layer's computation as a closure with that choice made and the
weights reshaped once: a sampler calling the same layer 16 times builds it once (on
this CPU the Python around a batch-1 conv costs as much as its arithmetic). Build and
call it under the same grad mode, after any weight update that replaces tensors.
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Callable, Iterator

import torch
import torch.nn.functional as F
from torch import nn

Kernel = Callable[[torch.Tensor], torch.Tensor]
SMALL_WEIGHT = 50_000  # measured crossover at batch 1 (64x64x5 faster in oneDNN, 128x128x5 not)


_FORCE_STOCK = contextvars.ContextVar("force_stock_kernels", default=False)


@contextlib.contextmanager
def stock_kernels() -> Iterator[None]:
    """Inside, every layer uses PyTorch's own kernels (a baseline for benchmarks)."""
    token = _FORCE_STOCK.set(True)
    try:
        yield
    finally:
        _FORCE_STOCK.reset(token)


def _stock(weight: torch.Tensor) -> bool:
    """Whether PyTorch's own kernel is the better choice for this layer now."""
    if weight.is_cuda or _FORCE_STOCK.get():
        return True
    return not torch.is_grad_enabled() and weight.numel() < SMALL_WEIGHT


def _gemm(weight_2d: torch.Tensor, bias: torch.Tensor | None, cols: torch.Tensor) -> torch.Tensor:
    """`(O, K) @ cols.T` + bias with `cols (N, K)` -> `(O, N)` (MKL's fastest orientation here)."""
    if bias is None:
        return torch.mm(weight_2d, cols.t())
    return torch.addmm(bias[:, None], weight_2d, cols.t())


class GemmConv1d(nn.Conv1d):
    """`nn.Conv1d` as one GEMM on CPU: `(B, C, L)` -> `(B, O, Lout)`.

    Groups, dilation and non-zero padding modes fall back to PyTorch's kernel.
    """

    def kernel(self) -> Kernel:
        weight, bias, padding = self.weight, self.bias, self.padding
        plain = self.groups == 1 and self.dilation == (1,) and self.padding_mode == "zeros"
        if isinstance(padding, str) or not plain or _stock(weight):
            return lambda x: self._conv_forward(x, weight, bias)
        o, (k,), (s,), (p,) = self.out_channels, self.kernel_size, self.stride, padding
        weight_2d = weight.view(o, -1)

        def conv(x: torch.Tensor) -> torch.Tensor:
            b, c, _ = x.shape
            cols = (F.pad(x, (p, p)) if p else x).unfold(2, k, s)  # (B, C, Lout, k)
            l_out = cols.shape[2]
            cols = cols.permute(0, 2, 1, 3).reshape(b * l_out, c * k)
            return _gemm(weight_2d, bias, cols).view(o, b, l_out).transpose(0, 1)

        return conv

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.kernel()(x)


class GemmConvTranspose1d(nn.ConvTranspose1d):
    """`nn.ConvTranspose1d(C, O, 4, stride 2, padding 1)` (the U-Net's 2x upsampling) on CPU.

    Output `y[2m + p]` sums `x[i] W[:, :, j]` over `2 i + j - 1 = 2m + p`, i.e.
    `y[2m] = x[m] W1 + x[m-1] W3` and `y[2m+1] = x[m+1] W0 + x[m] W2`: one GEMM over
    the windows `(x[m-1], x[m], x[m+1])` with a `(2 O, 3 C)` weight. `(B, C, L)` -> `(B, O, 2L)`.
    """

    def kernel(self) -> Kernel:
        layout = (self.kernel_size, self.stride, self.padding, self.output_padding, self.groups)
        if layout != ((4,), (2,), (1,), (0,), 1) or _stock(self.weight):
            return lambda x: super(GemmConvTranspose1d, self).forward(x)
        o = self.out_channels
        weight_2d = self._polyphase_weight()
        bias = None if self.bias is None else self.bias.repeat(2)

        def conv_transpose(x: torch.Tensor) -> torch.Tensor:
            b, c, length = x.shape
            cols = F.pad(x, (1, 1)).unfold(2, 3, 1).permute(0, 2, 1, 3).reshape(b * length, 3 * c)
            y = _gemm(weight_2d, bias, cols).view(2, o, b, length)
            return y.permute(2, 1, 3, 0).reshape(b, o, 2 * length)

        return conv_transpose

    def _polyphase_weight(self) -> torch.Tensor:
        """`(C, O, 4)` -> `(2 O, 3 C)`: rows [even outputs; odd outputs], columns (c, window)."""
        w = self.weight
        zero = torch.zeros_like(w[:, :, 0])
        even = torch.stack([w[:, :, 3], w[:, :, 1], zero], dim=-1)
        odd = torch.stack([zero, w[:, :, 2], w[:, :, 0]], dim=-1)
        return torch.cat([even, odd], dim=1).permute(1, 0, 2).reshape(2 * self.out_channels, -1)

    def forward(self, x: torch.Tensor, output_size: list[int] | None = None) -> torch.Tensor:
        if output_size is not None:
            return super().forward(x, output_size)
        return self.kernel()(x)
