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

from dexforce_core.errors import ConfigError, NotFoundError
from dexforce_core.kinds import MODEL_SIZES, Action, ModelSize, Observation
from dexforce_core.learn.checkpoint import load_policy, read_config
from dexforce_core.learn.config_json import from_json_dict
from dexforce_core.learn.data import load_episodes
from dexforce_core.learn.dataset import DatasetCfg, EpisodeDataset
from dexforce_core.learn.policy import DiffusionPolicyCfg
from dexforce_core.learn.rollout import policy_rollout
from dexforce_core.learn.train import TrainCfg, train
from dexforce_core.pipeline.files import write_episode
from dexforce_core.policy_runs import RUN_FILE
from dexforce_core.recording import read_meta
from dexforce_core.recording.paths import new_recording_file
from dexforce_core.tasks import TaskEnv
from dexforce_core.validate import check_int, choice

Progress = Callable[[float, str], None]
EVAL_SEED0 = 10_000  # evaluation configurations are disjoint from demo seeds 0..N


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
    progress: Progress | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> dict:
    """Train a Diffusion Policy on the successful Stage-2 recordings among `recordings` (one
    task; the first `limit` of them when given); returns a summary. Progress messages read
    `epoch=E/N loss=L eta_s=S`. `goal=False` hides the task's goal marker from state
    observations."""
    choice("model size", size, MODEL_SIZES)
    if limit is not None:
        check_int("limit", limit, lo=1)
    progress = progress or _noop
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
    out.mkdir(parents=True, exist_ok=True)
    run_info = {
        "task": tasks.pop(),
        "observation": observation,
        "action": action,
        "size": size,
        "goal": goal,
        "recordings": [Path(p).name for p in recordings],
    }
    (out / RUN_FILE).write_text(json.dumps(run_info, indent=2) + "\n")

    def report(p: dict) -> None:
        progress(
            p["fraction"],
            f"epoch={p['epoch']}/{epochs} loss={p['loss']:.5f} eta_s={p['eta_s']:.0f}",
        )

    tcfg = TrainCfg(epochs=epochs, batch_size=batch_size, seed=seed, num_threads=threads)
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
        **run_info,
    }


def evaluate(
    checkpoint: Path | str,
    out_dir: Path | str,
    *,
    n: int = 30,
    variant: str = "default",
    seed: int = EVAL_SEED0,
    progress: Progress | None = None,
) -> dict:
    """Closed-loop rollouts from `n` fixed initial configurations (seeds seed..seed+n-1),
    each recorded and labelled; returns the counts."""
    check_int("n", n, lo=1, hi=1000)
    run_dir = Path(checkpoint)
    if not (run_dir / RUN_FILE).is_file():
        raise NotFoundError(f"{run_dir} is not a policy run folder (no {RUN_FILE})")
    progress = progress or _noop
    info = json.loads((run_dir / RUN_FILE).read_text())
    dcfg = from_json_dict(DatasetCfg, read_config(run_dir)["dataset"])
    policy = load_policy(run_dir, ema=True)
    env = TaskEnv(info["task"], variant)
    counts = {"success": 0, "partial": 0, "failure": 0}
    rollouts = []
    for i in range(n):
        ep = policy_rollout(env, policy, dcfg, seed + i)
        counts[ep.outcome.label] += 1
        path = new_recording_file(out_dir, info["task"], "rollout", seed + i)
        write_episode(
            ep,
            env,
            path,
            stage="rollout",
            seed=seed + i,
            source_id=run_dir.name,
            extra={"policy": run_dir.name, "observation": dcfg.obs, "action": dcfg.action},
        )
        rollouts.append(str(path))
        progress((i + 1) / n, f"rollout {i + 1}/{n}: {ep.outcome.label} ({ep.outcome.reason})")
    result = {
        "run": run_dir.name,
        "task": info["task"],
        "variant": variant,
        "n": n,
        "seed": seed,
        "observation": dcfg.obs,
        "action": dcfg.action,
        **counts,
        "recordings": rollouts,
    }
    tmp = run_dir / f".eval-{variant}.json.tmp"
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    os.replace(tmp, run_dir / f"eval-{variant}.json")
    return result
