"""The pipeline's file-level steps: collect (Stage 1), replay (Stage 2), sweep.

Each takes files/arguments and returns a JSON-serialisable dict; `progress(fraction,
message)` is called as work advances (the server streams it, the CLI draws bars).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from dexforce_core.control import K_F_DEFAULT, check_k_f, force_informed_targets
from dexforce_core.errors import ConfigError
from dexforce_core.hand import WristCamera
from dexforce_core.pipeline.episodes import kinesthetic_demo, replay_targets
from dexforce_core.pipeline.files import load_demo, new_id, recording_path, write_episode
from dexforce_core.pipeline.sweep import K_F_STEP, sweep_arrays
from dexforce_core.recording import recording_id_from_path
from dexforce_core.tasks import TaskEnv
from dexforce_core.validate import choice

Progress = Callable[[float, str], None]
TARGET_KINDS = ("force_informed", "observed")
MAX_DEMOS = 10_000


def _noop(fraction: float, message: str) -> None:
    pass


def collect(
    task: str,
    n: int,
    seed: int,
    out_dir: Path | str,
    *,
    variant: str = "default",
    progress: Progress | None = None,
) -> dict:
    """Write `n` scripted kinesthetic demos (seeds seed..seed+n-1) under out_dir/task/.
    Failed demos are kept, labelled."""
    if not (isinstance(n, int) and 1 <= n <= MAX_DEMOS):
        raise ConfigError(f"n must be an integer in [1, {MAX_DEMOS}], got {n!r}")
    if not (isinstance(seed, int) and 0 <= seed < 2**31):
        raise ConfigError(f"seed must be an integer in [0, 2^31), got {seed!r}")
    progress = progress or _noop
    env = TaskEnv(task, variant)
    made, outcomes = [], []
    for i in range(n):
        ep = kinesthetic_demo(env, seed + i)
        path = recording_path(out_dir, task, new_id("kinesthetic", seed + i))
        write_episode(ep, env, path, stage="kinesthetic", seed=seed + i)
        made.append(str(path))
        outcomes.append(ep.outcome.label)
        progress((i + 1) / n, f"demo {i + 1}/{n}: {ep.outcome.label} ({ep.outcome.reason})")
    return {
        "task": task,
        "variant": variant,
        "n": n,
        "succeeded": outcomes.count("success"),
        "outcomes": outcomes,
        "recordings": made,
    }


def replay(
    recording: Path | str,
    out_dir: Path | str,
    *,
    k_f: float = K_F_DEFAULT,
    targets: str = "force_informed",
    images: bool = False,
    progress: Progress | None = None,
) -> dict:
    """Stage 2: replay a kinesthetic recording's targets with the impedance controller,
    robot only, and record the replay (wrist images when `images`)."""
    k_f = check_k_f(k_f)
    choice("targets", targets, TARGET_KINDS)
    progress = progress or _noop
    reader, init, variant, arrays = load_demo(recording)
    meta = reader.meta
    env = TaskEnv(meta.task, variant)
    if targets == "observed":
        k_f = 0.0  # x_o itself: the motion without the forces
    x_d = force_informed_targets(arrays["x_o"], arrays["f"], k_f)
    progress(0.05, f"replaying {len(x_d)} frames ({targets}, k_f={k_f:g})")
    camera = WristCamera(env.model, env.info.image_size) if images else None
    try:
        ep = replay_targets(env, init, x_d, camera=camera)
    finally:
        if camera is not None:
            camera.close()
    source = recording_id_from_path(recording)
    path = recording_path(out_dir, meta.task, new_id("replay", meta.seed))
    write_episode(
        ep,
        env,
        path,
        stage="replay",
        seed=meta.seed,
        source_id=source,
        k_f=k_f,
        extra={"targets": targets},
    )
    progress(1.0, f"{ep.outcome.label}: {ep.outcome.reason}")
    return {
        "outcome": ep.outcome.label,
        "reason": ep.outcome.reason,
        "recording": str(path),
        "source_id": source,
        "k_f": k_f,
        "targets": targets,
        "images": images,
    }


def sweep(
    recording: Path | str,
    *,
    workers: int | None = None,
    step: float = K_F_STEP,
    progress: Progress | None = None,
) -> dict:
    """The k_f sensitivity sweep on one kinesthetic recording (see pipeline.sweep)."""
    reader, init, variant, arrays = load_demo(recording)
    result = sweep_arrays(
        reader.meta.task,
        init,
        arrays["x_o"],
        arrays["f"],
        variant=variant,
        workers=workers,
        step=step,
        progress=progress,
    )
    return {"task": reader.meta.task, "source_id": recording_id_from_path(recording), **result}
