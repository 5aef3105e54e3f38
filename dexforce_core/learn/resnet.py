"""ResNet18 image encoder trained from scratch, as in Diffusion Policy's CNN variant.

torchvision's layout (conv 7x7/2, max-pool, four stages of two BasicBlocks with
64/128/256/512 channels, global average pool) with every BatchNorm replaced by
GroupNorm(C / 16 groups) and the classifier removed, so an image `(B, 3, H, W)`
maps to a feature `(B, 512)` (for the standard width 64). Inputs are expected in [-1, 1].
"""

from __future__ import annotations

import torch
from torch import nn

from dexforce_core.errors import ConfigError
from dexforce_core.validate import finite_float


def _norm(channels: int) -> nn.GroupNorm:
    return nn.GroupNorm(channels // 16, channels)


class BasicBlock(nn.Module):
    """Two 3x3 convolutions with a residual path; stride 2 halves H and W."""

    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False)
        self.norm1 = _norm(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False)
        self.norm2 = _norm(c_out)
        self.relu = nn.ReLU(inplace=True)
        self.shortcut: nn.Module = nn.Identity()
        if stride != 1 or c_in != c_out:
            self.shortcut = nn.Sequential(
                nn.Conv2d(c_in, c_out, 1, stride, bias=False), _norm(c_out)
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.relu(self.norm1(self.conv1(x)))
        out = self.norm2(self.conv2(out))
        return self.relu(out + self.shortcut(x))


class ResNet18(nn.Module):
    """`(B, 3, H, W)` -> `(B, 8 width)`; `width` 64 is the standard network; any H, W >= 32."""

    def __init__(self, width: int = 64) -> None:
        super().__init__()
        self.feature_dim = 8 * width
        self.stem = nn.Sequential(
            nn.Conv2d(3, width, 7, 2, 3, bias=False),
            _norm(width),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(3, 2, 1),
        )
        layers, c_in = [], width
        for c_out, stride in ((width, 1), (2 * width, 2), (4 * width, 2), (8 * width, 2)):
            layers += [BasicBlock(c_in, c_out, stride), BasicBlock(c_out, c_out, 1)]
            c_in = c_out
        self.layers = nn.Sequential(*layers)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layers(self.stem(x)).mean(dim=(2, 3))


class CropAugment(nn.Module):
    """Random crop of `ratio` of each side in training, the centre crop in eval.

    `(B, C, H, W)` -> `(B, C, h, w)` with `h = round(ratio H)`, `w = round(ratio W)`;
    each image of the batch gets its own random offset. Memory format is kept.
    """

    def __init__(self, height: int, width: int, ratio: float = 0.9) -> None:
        super().__init__()
        finite_float("crop ratio", ratio, lo=0.1, hi=1.0)
        self.in_hw = (height, width)
        self.out_hw = (max(1, round(ratio * height)), max(1, round(ratio * width)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if tuple(x.shape[-2:]) != self.in_hw:
            raise ConfigError(f"images must be {self.in_hw} (H, W), got {tuple(x.shape[-2:])}")
        (h, w), (ch, cw) = self.in_hw, self.out_hw
        if not self.training:
            y0, x0 = (h - ch) // 2, (w - cw) // 2
            return x[..., y0 : y0 + ch, x0 : x0 + cw]
        b = x.shape[0]
        top = torch.randint(0, h - ch + 1, (b, 1, 1), device=x.device)
        left = torch.randint(0, w - cw + 1, (b, 1, 1), device=x.device)
        rows = top + torch.arange(ch, device=x.device).view(1, ch, 1)
        cols = left + torch.arange(cw, device=x.device).view(1, 1, cw)
        batch = torch.arange(b, device=x.device).view(b, 1, 1)
        # Advanced indexing puts the indexed axes first: (B, ch, cw, C) -> (B, C, ch, cw).
        return x.permute(0, 2, 3, 1)[batch, rows, cols].permute(0, 3, 1, 2)
