"""Min/max normalisation of observation and action features to [-1, 1].

For each key and feature `d`, fitted on the training set:

    y = scale_d * x + offset_d,   scale_d = 2 / (max_d - min_d),   offset_d = -1 - scale_d * min_d

so `min_d -> -1` and `max_d -> 1`. A feature whose range is below `range_eps` (a
constant, e.g. a finger that never touches anything) gets `scale_d = 1` and is mapped
to `x - min_d`, i.e. 0 on the training data, instead of dividing by ~0.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch
from torch import nn

from dexforce_core.errors import ConfigError

RANGE_EPS = 1e-4


class MinMaxNormalizer(nn.Module):
    """Per-key affine maps to [-1, 1]; its buffers travel with the policy (`.to(device)`).

    Buffers are named `<key>_scale` and `<key>_offset`, each of shape `(D,)`, plus
    `<key>_min` and `<key>_max` kept for inspection.
    """

    def __init__(self) -> None:
        super().__init__()
        self.keys: tuple[str, ...] = ()

    @classmethod
    def fit(
        cls, data: Mapping[str, np.ndarray | torch.Tensor], range_eps: float = RANGE_EPS
    ) -> MinMaxNormalizer:
        """Fit on arrays of shape `(N, ..., D)`; statistics run over all leading axes."""
        norm = cls()
        for key, value in data.items():
            x = torch.as_tensor(np.asarray(value), dtype=torch.float32)
            if x.ndim < 2:
                raise ConfigError(f"normaliser input {key!r} must have shape (N, ..., D)")
            x = x.reshape(int(np.prod(x.shape[:-1])), x.shape[-1])
            if x.shape[0] == 0:
                raise ConfigError(f"normaliser input {key!r} is empty; need at least one row")
            if not torch.isfinite(x).all():
                raise ConfigError(f"normaliser input {key!r} contains NaN or Inf")
            lo, hi = x.min(dim=0).values, x.max(dim=0).values
            norm._add(key, lo, hi, range_eps)
        return norm

    def _add(self, key: str, lo: torch.Tensor, hi: torch.Tensor, range_eps: float) -> None:
        if not key.isidentifier():
            raise ConfigError(f"normaliser key {key!r} must be a Python identifier")
        span = hi - lo
        constant = span < range_eps
        scale = torch.where(constant, torch.ones_like(span), 2.0 / span.clamp_min(range_eps))
        offset = torch.where(constant, -lo, -1.0 - scale * lo)
        for name, value in (("min", lo), ("max", hi), ("scale", scale), ("offset", offset)):
            self.register_buffer(f"{key}_{name}", value.clone())
        self.keys = (*self.keys, key)

    def _affine(self, key: str) -> tuple[torch.Tensor, torch.Tensor]:
        if key not in self.keys:
            raise ConfigError(
                f"unknown normaliser key {key!r}; fitted keys: {', '.join(self.keys)}"
            )
        return getattr(self, f"{key}_scale"), getattr(self, f"{key}_offset")

    def normalize(self, key: str, x: torch.Tensor) -> torch.Tensor:
        """Map raw `x` of shape `(..., D)` to normalised values (training data in [-1, 1])."""
        scale, offset = self._affine(key)
        return torch.addcmul(offset, x, scale)

    def unnormalize(self, key: str, y: torch.Tensor) -> torch.Tensor:
        """Inverse of `normalize`: `x = (y - offset) / scale`, shape `(..., D)`."""
        scale, offset = self._affine(key)
        return (y - offset) / scale

    @classmethod
    def from_state_dict(cls, state: Mapping[str, torch.Tensor]) -> MinMaxNormalizer:
        """Rebuild from `state_dict()` output (e.g. read back from safetensors)."""
        norm = cls()
        keys = sorted({name.rsplit("_", 1)[0] for name in state})
        for key in keys:
            needed = [f"{key}_{n}" for n in ("min", "max", "scale", "offset")]
            missing = [n for n in needed if n not in state]
            if missing:
                raise ConfigError(f"normaliser state lacks {', '.join(missing)}")
            for name in needed:
                norm.register_buffer(name, torch.as_tensor(state[name]).clone())
            norm.keys = (*norm.keys, key)
        return norm
