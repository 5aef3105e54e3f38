"""Policy checkpoints: `config.json` + `model.safetensors`, written atomically, never pickled.

`config.json` holds the policy config, the run's other configs (dataset, train), the
epoch/step counters and summary metrics. `model.safetensors` holds tensors under
prefixes: `model/` (policy weights, normaliser included as `model/normalizer.*`),
`ema/` (EMA weights), `optim/<param index>/<name>` (optimiser state; its param
groups go to the file's metadata as JSON) and `counters/` (epoch, step, ema_step).

Each file is written to a temporary file in the same directory, fsynced, then
`os.replace`d, so a crash leaves the previous checkpoint intact. The weights file is
replaced first; its `counters/` are the authority if the two files ever disagree.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save_file

from dexforce_core.errors import ConfigError, NotFoundError
from dexforce_core.learn.config_json import from_json_dict, to_json_dict
from dexforce_core.learn.ema import Ema
from dexforce_core.learn.normalizer import MinMaxNormalizer
from dexforce_core.learn.policy import DiffusionPolicy, DiffusionPolicyCfg
from dexforce_core.policy_runs import CONFIG_FILE, WEIGHTS_FILE

FORMAT = "dexforce-diffusion-policy/1"


def save_checkpoint(
    directory: str | Path,
    policy: DiffusionPolicy,
    *,
    ema: Ema | None = None,
    optimizer: torch.optim.Optimizer | None = None,
    configs: dict[str, Any] | None = None,
    epoch: int = 0,
    step: int = 0,
    metrics: dict[str, Any] | None = None,
) -> Path:
    """Write the checkpoint into `directory` (created if needed); returns the directory.

    `configs` maps names (e.g. "dataset", "train") to config dataclasses or dicts.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    tensors = _prefixed("model/", policy.state_dict())
    counters = {"epoch": epoch, "step": step}
    if ema is not None:
        tensors.update(_prefixed("ema/", ema.averaged.state_dict()))
        counters["ema_step"] = ema.optimization_step
    metadata = {"format": FORMAT}
    if optimizer is not None:
        state = optimizer.state_dict()
        for index, values in state["state"].items():
            for name, value in values.items():
                tensors[f"optim/{index}/{name}"] = torch.as_tensor(value)
        metadata["optimizer_param_groups"] = json.dumps(state["param_groups"])
    for name, value in counters.items():
        tensors[f"counters/{name}"] = torch.tensor([value], dtype=torch.int64)
    _atomic(directory / WEIGHTS_FILE, lambda tmp: save_file(tensors, tmp, metadata=metadata))
    config: dict[str, Any] = {"format": FORMAT, "policy": to_json_dict(policy.cfg)}
    for name, cfg in (configs or {}).items():
        config[name] = cfg if isinstance(cfg, dict) else to_json_dict(cfg)
    config.update(epoch=epoch, step=step, metrics=metrics or {})
    text = json.dumps(config, indent=2) + "\n"
    _atomic(directory / CONFIG_FILE, lambda tmp: Path(tmp).write_text(text))
    return directory


def _prefixed(prefix: str, state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {prefix + k: v.detach().to("cpu").contiguous() for k, v in state.items()}


def _atomic(path: Path, write: Callable[[str], object]) -> None:
    """Run `write(tmp_path)`, fsync the file, rename it over `path`, fsync the directory."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def read_config(directory: str | Path) -> dict[str, Any]:
    """The parsed `config.json` of a checkpoint directory."""
    path = Path(directory) / CONFIG_FILE
    if not path.is_file():
        raise NotFoundError(f"no checkpoint at {directory}: {CONFIG_FILE} is missing")
    try:
        config = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"checkpoint config {path} is unreadable: {exc}") from None
    if not isinstance(config, dict) or config.get("format") != FORMAT:
        raise ConfigError(f"{path} is not a {FORMAT} checkpoint config")
    return config


def read_tensors(directory: str | Path) -> tuple[dict[str, torch.Tensor], dict[str, str]]:
    """All tensors (on CPU) and the metadata of a checkpoint's weights file."""
    path = Path(directory) / WEIGHTS_FILE
    if not path.is_file():
        raise NotFoundError(f"no checkpoint at {directory}: {WEIGHTS_FILE} is missing")
    try:
        with safe_open(str(path), framework="pt") as f:
            metadata = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 (not a dict)
    except (OSError, SafetensorError) as exc:
        raise ConfigError(f"checkpoint weights {path} are unreadable: {exc}") from None
    return tensors, metadata


def _section(tensors: dict[str, torch.Tensor], prefix: str) -> dict[str, torch.Tensor]:
    return {k[len(prefix) :]: v for k, v in tensors.items() if k.startswith(prefix)}


def build_policy(cfg: DiffusionPolicyCfg, weights: dict[str, torch.Tensor]) -> DiffusionPolicy:
    """A policy of `cfg` holding `weights` (a policy state dict, normaliser included)."""
    normalizer = MinMaxNormalizer.from_state_dict(_section(weights, "normalizer."))
    policy = DiffusionPolicy(cfg, normalizer)
    policy.load_state_dict(weights)
    return policy


def load_policy(
    directory: str | Path, ema: bool = True, device: str | torch.device = "cpu"
) -> DiffusionPolicy:
    """The checkpoint's policy in eval mode on `device`; EMA weights when `ema` and present."""
    cfg = from_json_dict(DiffusionPolicyCfg, read_config(directory)["policy"])
    tensors, _ = read_tensors(directory)
    weights = _section(tensors, "ema/") if ema else {}
    policy = build_policy(cfg, weights or _section(tensors, "model/"))
    return policy.to(device).eval()


def restore_training(
    directory: str | Path,
    policy: DiffusionPolicy,
    ema: Ema,
    optimizer: torch.optim.Optimizer,
) -> tuple[int, int]:
    """Load weights, EMA, optimiser state into existing objects; returns `(epoch, step)`."""
    tensors, metadata = read_tensors(directory)
    policy.load_state_dict(_section(tensors, "model/"))
    ema.averaged.load_state_dict(_section(tensors, "ema/"))
    counters = {k: int(v.item()) for k, v in _section(tensors, "counters/").items()}
    ema.optimization_step = counters.get("ema_step", 0)
    state: dict[int, dict[str, torch.Tensor]] = {}
    for key, value in _section(tensors, "optim/").items():
        index, name = key.split("/", 1)
        state.setdefault(int(index), {})[name] = value
    groups = json.loads(metadata.get("optimizer_param_groups", "[]"))
    if groups:
        optimizer.load_state_dict({"state": state, "param_groups": groups})
    return counters.get("epoch", 0), counters.get("step", 0)
