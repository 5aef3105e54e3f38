"""File-level training and evaluation: what `dexforce train/evaluate` and the jobs run.

A run folder (`recordings/policies/<run>/`) holds the checkpoint (`config.json`,
`model.safetensors`, `metrics.json`, `loss.png`) and `run.json`: the task, the
observation and action variants and the recordings it was trained on. Evaluation
writes each rollout as a recording (stage `rollout`) under `<data_dir>/<task>/` and
`eval-<variant>.json` with the counts into the run folder.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import torch

from dexforce_core.errors import ConfigError, NotFoundError
from dexforce_core.kinds import MODEL_SIZES, Action, ModelSize, Observation
from dexforce_core.learn.checkpoint import load_policy, read_config
from dexforce_core.learn.config_json import from_json_dict
from dexforce_core.learn.data import load_episodes
from dexforce_core.learn.dataset import DatasetCfg, EpisodeDataset
from dexforce_core.learn.distributed import Dist
from dexforce_core.learn.launch import run_torchrun
from dexforce_core.learn.policy import DiffusionPolicyCfg
from dexforce_core.learn.rollout import policy_rollout, policy_rollouts
from dexforce_core.learn.train import TrainCfg, train
from dexforce_core.pipeline.episodes import Episode
from dexforce_core.pipeline.files import write_episode
from dexforce_core.policy_runs import RUN_FILE
from dexforce_core.pool import open_pool
from dexforce_core.recording import read_meta
from dexforce_core.recording.paths import new_recording_file
from dexforce_core.tasks import TaskEnv
from dexforce_core.validate import check_int, choice

Progress = Callable[[float, str], None]
EVAL_SEED0 = 10_000  # evaluation configurations are disjoint from demo seeds 0..N
MAX_NPROC = 64
LOCKSTEP_BATCH = 16
"""Rollouts planned in one batch on a GPU by default."""
_LAUNCH_ARGS = (
    "recordings", "out_dir", "observation", "action", "epochs", "seed", "resume", "size",
    "batch_size", "threads", "goal", "limit", "nproc", "device", "precision",
)  # fmt: skip
"""train_policy's arguments a torchrun rank gets (all but the callbacks)."""


def _noop(fraction: float, message: str) -> None:
    pass


def train_policy(
    recordings: Sequence[Path | str],
    out_dir: Path | str,
    *,
    observation: Observation = "state_ft",
    action: Action = "force_informed",
    epochs: int = 100,
    seed: int = 0,
    resume: bool = False,
    size: ModelSize = "small",
    batch_size: int = 64,
    threads: int | None = None,
    goal: bool = True,
    limit: int | None = None,
    nproc: int = 1,
    device: str = "auto",
    precision: str = "fp32",
    progress: Progress | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> dict:
    """Train a Diffusion Policy on the successful Stage-2 recordings among `recordings` (one
    task; the first `limit` of them when given); returns a summary. Progress messages read
    `epoch=E/N loss=L eta_s=S`. `goal=False` hides the task's goal marker from state
    observations. `nproc` > 1 trains data-parallel on that many ranks under torchrun
    (`learn.launch`; GPUs with NCCL, else CPU processes with gloo): the same steps and
    schedule, each global batch split across the ranks. `device` "auto" picks CUDA when
    there is one; `precision` "bf16" trains under bf16 autocast."""
    choice("model size", size, MODEL_SIZES)
    if limit is not None:
        check_int("limit", limit, lo=1)
    check_int("nproc", nproc, lo=1, hi=MAX_NPROC)
    tcfg = TrainCfg(
        epochs=epochs, batch_size=batch_size, seed=seed, num_threads=threads, device=device,
        precision=precision,
    )  # fmt: skip
    progress = progress or _noop
    if nproc > 1 and Dist.current().world == 1:
        return run_torchrun(
            {k: v for k, v in locals().items() if k in _LAUNCH_ARGS}, nproc, progress
        )
    metas = [read_meta(p) for p in recordings]
    skipped = [
        Path(p).name for p, m in zip(recordings, metas, strict=True) if m.success != "success"
    ]
    recordings = [p for p, m in zip(recordings, metas, strict=True) if m.success == "success"]
    recordings = recordings[:limit]
    if not recordings:
        raise ConfigError(f"none of the {len(metas)} recordings is a successful demonstration")
    tasks = {m.task for m in metas}
    if len(tasks) != 1:
        raise ConfigError(f"training recordings must all be of one task, got {sorted(tasks)}")
    dcfg = DatasetCfg(obs=observation, action=action, goal=goal)
    episodes = load_episodes(recordings, images=dcfg.uses_image)
    dataset = EpisodeDataset(episodes, dcfg)
    pcfg = DiffusionPolicyCfg.of_size(
        size, dataset.state_dim, dataset.action_dim, dataset.image_shape
    )
    out = Path(out_dir)
    if Dist.current().main:
        out.mkdir(parents=True, exist_ok=True)
    run_info = {
        "task": tasks.pop(),
        "observation": observation,
        "action": action,
        "size": size,
        "goal": goal,
        "recordings": [Path(p).name for p in recordings],
    }
    if Dist.current().main:
        (out / RUN_FILE).write_text(json.dumps(run_info, indent=2) + "\n")

    def report(p: dict) -> None:
        progress(
            p["fraction"],
            f"epoch={p['epoch']}/{epochs} loss={p['loss']:.5f} eta_s={p['eta_s']:.0f}",
        )

    result = train(
        dataset, pcfg, dcfg, tcfg, out, progress=report, resume=resume, should_stop=should_stop
    )
    return {
        "run": out.name,
        "checkpoint": str(out),
        "epochs": result.epoch,
        "steps": result.step,
        "stopped": result.stopped,
        "final_loss": result.losses[-1] if result.losses else None,
        "windows": len(dataset),
        "episodes": len(episodes),
        "skipped_unsuccessful": skipped,
        "nproc": Dist.current().world,
        **run_info,
    }


def evaluate(
    checkpoint: Path | str,
    out_dir: Path | str,
    *,
    n: int = 30,
    variant: str = "default",
    seed: int = EVAL_SEED0,
    workers: int | None = None,
    backend: str | None = None,
    device: str = "auto",
    batch: int | None = None,
    progress: Progress | None = None,
) -> dict:
    """Closed-loop rollouts from `n` fixed initial configurations (seeds seed..seed+n-1),
    each recorded and labelled; returns the counts.

    On the CPU, rollouts run in parallel on an episode pool (`workers`/`backend`, see
    dexforce_core.pool); each worker loads the policy once and runs torch on one
    thread, so outcomes do not depend on the pool. On CUDA (`device` "auto" with a GPU,
    or "cuda"), or with `batch`, `batch` rollouts (default min(n, 16)) run in lockstep
    in this process and the policy plans for all of them in one batched inference.
    """
    check_int("n", n, lo=1, hi=1000)
    if batch is not None:
        check_int("batch", batch, lo=1, hi=1000)
    run_dir = Path(checkpoint)
    if not (run_dir / RUN_FILE).is_file():
        raise NotFoundError(f"{run_dir} is not a policy run folder (no {RUN_FILE})")
    progress = progress or _noop
    info = json.loads((run_dir / RUN_FILE).read_text())
    dcfg = from_json_dict(DatasetCfg, read_config(run_dir)["dataset"])
    dev = TrainCfg(device=device).resolve_device()
    counts = {"success": 0, "partial": 0, "failure": 0}

    def done(i: int, row: dict) -> None:
        counts[row["outcome"]] += 1
        k = sum(counts.values())
        progress(k / n, f"rollout {k}/{n}: {row['outcome']} ({row['reason']})")

    seeds = list(range(seed, seed + n))
    init = (str(run_dir), variant, str(out_dir))
    if batch is not None or dev.type == "cuda":
        rows = _lockstep(init, seeds, batch or min(n, LOCKSTEP_BATCH), dev, done)
    else:
        with open_pool(_rollout_init, init, workers=workers, backend=backend, items=n) as pool:
            rows = pool.map(_rollout_one, seeds, on_done=done)
    result = {
        "run": run_dir.name,
        "task": info["task"],
        "variant": variant,
        "n": n,
        "seed": seed,
        "observation": dcfg.obs,
        "action": dcfg.action,
        **counts,
        "recordings": [r["recording"] for r in rows],
    }
    tmp = run_dir / f".eval-{variant}.json.tmp"
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    os.replace(tmp, run_dir / f"eval-{variant}.json")
    return result


def _rollout_init(
    run_dir: str, variant: str, out_dir: str, device: torch.device | None = None
) -> dict:
    """A worker's state: the policy (EMA weights), its dataset config and the scene. A
    pool worker (no `device`) runs torch on one thread: a rollout per core, and one
    thread also fixes the float sums."""
    if device is None:
        torch.set_num_threads(1)
    info = json.loads((Path(run_dir) / RUN_FILE).read_text())
    return {
        "policy": load_policy(run_dir, ema=True, device=device or "cpu").use_channels_last(),
        "dcfg": from_json_dict(DatasetCfg, read_config(run_dir)["dataset"]),
        "env": TaskEnv(info["task"], variant),
        "run": Path(run_dir).name,
        "out_dir": out_dir,
    }


def _rollout_one(w: dict, seed: int) -> dict:
    """One rollout from `seed`, recorded; its file and outcome."""
    return _record(w, w["env"], seed, policy_rollout(w["env"], w["policy"], w["dcfg"], seed))


def _lockstep(
    init: tuple[str, str, str], seeds: list[int], batch: int, device: torch.device,
    done: Callable,
) -> list[dict]:  # fmt: skip
    """Rollouts `batch` at a time in this process, the policy planning for each batch at
    once (see `policy_rollouts`)."""
    run_dir, variant, out_dir = init
    w = _rollout_init(run_dir, variant, out_dir, device)
    envs = [w["env"]] + [TaskEnv(w["env"].info.name, w["env"].variant) for _ in range(batch - 1)]
    rows: list[dict] = []
    for start in range(0, len(seeds), batch):
        chunk = seeds[start : start + batch]
        episodes = policy_rollouts(envs[: len(chunk)], w["policy"], w["dcfg"], chunk)
        for env, s, ep in zip(envs, chunk, episodes, strict=False):
            rows.append(_record(w, env, s, ep))
            done(len(rows) - 1, rows[-1])
    return rows


def _record(w: dict, env: TaskEnv, seed: int, ep: Episode) -> dict:
    """Write a rollout as a recording; its file and outcome."""
    dcfg = w["dcfg"]
    path = new_recording_file(w["out_dir"], env.info.name, "rollout", seed)
    write_episode(
        ep, env, path, stage="rollout", seed=seed, source_id=w["run"],
        extra={"policy": w["run"], "observation": dcfg.obs, "action": dcfg.action},
    )  # fmt: skip
    return {"recording": str(path), "outcome": ep.outcome.label, "reason": ep.outcome.reason}
