"""Diffusion Policy (CNN variant): observation encoder + conditional 1-D U-Net + DDPM/DDIM.

Shapes: observations `state (B, To, Ds)` and, for image variants, `image (B, To, 3,
H, W)` in [0, 1]; actions `(B, horizon, Da)`. Training adds DDPM noise at a random
step `k` to the normalised action window and regresses the noise (epsilon); inference
starts from Gaussian noise and runs `num_inference_steps` DDIM steps, encoding the
observation once. Values in and out are unnormalised (metres, newtons); the fitted
`MinMaxNormalizer` lives inside the policy and its checkpoint.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from diffusers.schedulers.scheduling_ddim import DDIMScheduler
from diffusers.schedulers.scheduling_ddpm import DDPMScheduler
from torch import nn

from dexforce_core.errors import ConfigError
from dexforce_core.kinds import MODEL_SIZES, ModelSize
from dexforce_core.learn.ddim import FusedDdim
from dexforce_core.learn.normalizer import MinMaxNormalizer
from dexforce_core.learn.resnet import CropAugment, ResNet18
from dexforce_core.learn.unet import ConditionalUnet1D
from dexforce_core.validate import check_int, choice, finite_float

BETA_SCHEDULES = ("squaredcos_cap_v2", "linear", "scaled_linear")
SIZES: dict[ModelSize, dict] = {
    "tiny": {
        "down_dims": (64, 128),
        "kernel_size": 3,
        "diffusion_step_embed_dim": 32,
        "num_inference_steps": 8,
        "encoder_width": 16,
    },
    "small": {"down_dims": (64, 128, 256)},
    "paper": {"down_dims": (256, 512, 1024)},
}
"""What each model size changes from the defaults (Diffusion Policy's CNN values)."""


@dataclass(frozen=True)
class DiffusionPolicyCfg:
    """Sizes and noise schedule of a policy; `image_shape` `(3, H, W)` or None (state only).

    `encoder_width` is the ResNet18's first-stage width (64 = the standard network;
    features are `8 * encoder_width`-d). Defaults are Diffusion Policy's CNN values.
    """

    state_dim: int
    action_dim: int
    image_shape: tuple[int, int, int] | None = None
    horizon: int = 16
    n_obs_steps: int = 2
    n_action_steps: int = 8
    down_dims: tuple[int, ...] = (256, 512, 1024)
    kernel_size: int = 5
    n_groups: int = 8
    diffusion_step_embed_dim: int = 128
    num_train_timesteps: int = 100
    beta_schedule: str = "squaredcos_cap_v2"
    prediction_type: str = "epsilon"
    clip_sample: bool = True
    num_inference_steps: int = 16
    crop_ratio: float = 0.9
    encoder_width: int = 64

    def __post_init__(self) -> None:
        check_int("state_dim", self.state_dim, lo=0)
        check_int("action_dim", self.action_dim, lo=1)
        check_int("n_obs_steps", self.n_obs_steps, lo=1, hi=self.horizon)
        check_int("n_action_steps", self.n_action_steps, lo=1)
        if self.n_obs_steps + self.n_action_steps - 1 > self.horizon:
            raise ConfigError(f"n_obs_steps + n_action_steps - 1 must be <= horizon {self.horizon}")
        if not isinstance(self.down_dims, tuple) or not self.down_dims:
            raise ConfigError(f"down_dims must be a non-empty tuple, got {self.down_dims!r}")
        for d in self.down_dims:
            check_int("down_dims entry", d, lo=self.n_groups)
            if d % self.n_groups:
                raise ConfigError(f"down_dims {self.down_dims} must be multiples of n_groups")
        levels = 2 ** (len(self.down_dims) - 1)
        if check_int("horizon", self.horizon, lo=1) % levels:
            raise ConfigError(
                f"horizon {self.horizon} must be a multiple of {levels} for {self.down_dims}"
            )
        if check_int("kernel_size", self.kernel_size, lo=1) % 2 == 0:
            raise ConfigError(f"kernel_size must be odd, got {self.kernel_size}")
        check_int("diffusion_step_embed_dim", self.diffusion_step_embed_dim, lo=4)
        check_int("num_train_timesteps", self.num_train_timesteps, lo=1)
        check_int(
            "num_inference_steps", self.num_inference_steps, lo=1, hi=self.num_train_timesteps
        )
        choice("beta_schedule", self.beta_schedule, BETA_SCHEDULES)
        choice("prediction_type", self.prediction_type, ("epsilon",))
        finite_float("crop_ratio", self.crop_ratio, lo=0.1, hi=1.0)
        check_int("encoder_width", self.encoder_width, lo=16)
        if self.encoder_width % 16:
            raise ConfigError(f"encoder_width must be a multiple of 16, got {self.encoder_width}")
        self._check_image_shape()

    def _check_image_shape(self) -> None:
        shape = self.image_shape
        if shape is None:
            if self.state_dim == 0:
                raise ConfigError("a policy without images needs state_dim >= 1")
            return
        if not isinstance(shape, tuple) or len(shape) != 3 or shape[0] != 3:
            raise ConfigError(f"image_shape must be (3, H, W) or None, got {shape!r}")
        for side in shape[1:]:
            check_int("image side", side, lo=32)

    @classmethod
    def of_size(
        cls,
        size: ModelSize,
        state_dim: int,
        action_dim: int,
        image_shape: tuple[int, int, int] | None = None,
    ) -> DiffusionPolicyCfg:
        """The configuration of a named model size (see `SIZES`) for these dimensions."""
        choice("model size", size, MODEL_SIZES)
        return cls(
            state_dim=state_dim, action_dim=action_dim, image_shape=image_shape, **SIZES[size]
        )

    @classmethod
    def tiny(
        cls, state_dim: int, action_dim: int, image_shape: tuple[int, int, int] | None = None
    ) -> DiffusionPolicyCfg:
        """A seconds-to-train configuration for tests (same structure, small widths)."""
        return cls.of_size("tiny", state_dim, action_dim, image_shape)


class ObsEncoder(nn.Module):
    """Normalised `state (B, To, Ds)` [+ `image (B, To, 3, H, W)` in [0, 1]] -> `(B, To * Dobs)`.

    Images are mapped to [-1, 1], cropped and encoded by ResNet18, all observation
    steps in one batch; `Dobs = Ds + 8 * encoder_width` with images, `Ds` without.
    """

    def __init__(self, cfg: DiffusionPolicyCfg) -> None:
        super().__init__()
        self.crop: CropAugment | None = None
        self.resnet: ResNet18 | None = None
        self.feature_dim = cfg.state_dim
        if cfg.image_shape is not None:
            self.crop = CropAugment(cfg.image_shape[1], cfg.image_shape[2], cfg.crop_ratio)
            self.resnet = ResNet18(cfg.encoder_width)
            self.feature_dim += self.resnet.feature_dim

    def forward(self, state: torch.Tensor, image: torch.Tensor | None) -> torch.Tensor:
        b, to = state.shape[:2]
        parts = [state]
        if self.resnet is not None and self.crop is not None:
            if image is None:
                raise ConfigError("this policy observes images; obs['image'] is missing")
            x = self.crop(image.flatten(0, 1).mul(2.0).sub_(1.0))
            parts.append(self.resnet(x).view(b, to, -1))
        return torch.cat(parts, dim=-1).flatten(1)


class DiffusionPolicy(nn.Module):
    """`compute_loss(batch)` for training, `predict_action(obs)` for control."""

    def __init__(self, cfg: DiffusionPolicyCfg, normalizer: MinMaxNormalizer) -> None:
        super().__init__()
        missing = [k for k in ("state", "action") if k not in normalizer.keys]
        if missing:
            raise ConfigError(
                f"normaliser lacks key(s) {', '.join(missing)}; fit it on the dataset"
            )
        self.cfg = cfg
        self.normalizer = normalizer
        self.obs_encoder = ObsEncoder(cfg)
        self.unet = ConditionalUnet1D(
            input_dim=cfg.action_dim,
            global_cond_dim=cfg.n_obs_steps * self.obs_encoder.feature_dim,
            down_dims=cfg.down_dims,
            kernel_size=cfg.kernel_size,
            n_groups=cfg.n_groups,
            step_embed_dim=cfg.diffusion_step_embed_dim,
        )
        schedule = dict(
            num_train_timesteps=cfg.num_train_timesteps,
            beta_schedule=cfg.beta_schedule,
            clip_sample=cfg.clip_sample,
            prediction_type=cfg.prediction_type,
        )
        self.noise_scheduler = DDPMScheduler(**schedule)
        self.sampler = FusedDdim(DDIMScheduler(**schedule), cfg.num_inference_steps)

    def use_channels_last(self) -> DiffusionPolicy:
        """On CUDA, the image encoder's weights in channels_last (cuDNN's fast layout for
        convolutions); elsewhere, nothing changes. Returns the policy."""
        resnet = self.obs_encoder.resnet
        if resnet is not None and self.unet.film.weight.is_cuda:
            resnet.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
        return self

    def encode_obs(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """Raw `obs` (first `n_obs_steps` used) -> global condition `(B, To * Dobs)`."""
        to = self.cfg.n_obs_steps
        state = self.normalizer.normalize("state", obs["state"][:, :to])
        image = obs["image"][:, :to] if "image" in obs else None
        return self.obs_encoder(state, image)

    def compute_loss(self, batch: dict) -> torch.Tensor:
        """Mean squared error of the predicted noise; `batch["action"]` `(B, horizon, Da)`."""
        action = self.normalizer.normalize("action", batch["action"])
        cond = self.encode_obs(batch["obs"])
        noise = torch.randn_like(action)
        k = torch.randint(0, self.cfg.num_train_timesteps, (action.shape[0],), device=action.device)
        noisy = self.noise_scheduler.add_noise(action, noise, k)
        return F.mse_loss(self.unet(noisy, k, cond), noise)

    @torch.inference_mode()
    def predict_action(
        self,
        obs: dict[str, torch.Tensor],
        generator: torch.Generator | None = None,
        noise: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """Sample actions: `action (B, Ta, Da)` and `action_pred (B, horizon, Da)`.

        `action` are the `n_action_steps` to execute, starting at the last observed step.
        `generator` (a CPU generator) makes the initial noise reproducible; `noise`
        `(B, horizon, Da)` gives it outright (a batch of rollouts, each with its own
        generator). `obs` may be on the CPU; the outputs are on the policy's device.
        Call `.eval()` first (`load_policy` does) so images are centre-cropped.
        """
        device = self.unet.film.weight.device
        cond = self.encode_obs({k: v.to(device) for k, v in obs.items()})
        film_cond = self.unet.film_cond(cond)
        film_step = self.unet.film_step(self.sampler.timesteps.to(device))
        shape = (cond.shape[0], self.cfg.horizon, self.cfg.action_dim)
        x = (noise if noise is not None else torch.randn(shape, generator=generator)).to(device)
        denoise = self.unet.denoiser()
        for i in range(len(self.sampler)):
            eps = denoise(x, film_cond + film_step[i])
            x = self.sampler.step(i, x, eps)
        action_pred = self.normalizer.unnormalize("action", x)
        start = self.cfg.n_obs_steps - 1
        return {
            "action": action_pred[:, start : start + self.cfg.n_action_steps],
            "action_pred": action_pred,
        }
