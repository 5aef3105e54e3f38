"""The pipeline's file-level steps: collect (Stage 1), replay (Stage 2), sweep.

Each takes files/arguments and returns a JSON-serialisable dict; `progress(fraction,
message)` is called as work advances (the server streams it, the CLI draws bars).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from dexforce_core.control import K_F_DEFAULT, check_k_f, force_informed_targets
from dexforce_core.fidelity import Forces, fidelity_report
from dexforce_core.hand import WristCamera
from dexforce_core.kinds import TARGET_KINDS, TargetKind
from dexforce_core.pipeline.episodes import kinesthetic_demo, replay_targets
from dexforce_core.pipeline.files import load_demo, write_episode
from dexforce_core.pipeline.sweep import K_F_STEP, sweep_arrays
from dexforce_core.pool import open_pool
from dexforce_core.recording.paths import new_recording_file
from dexforce_core.tasks import TaskEnv
from dexforce_core.validate import check_int, choice

Progress = Callable[[float, str], None]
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
    workers: int | None = None,
    backend: str | None = None,
    progress: Progress | None = None,
) -> dict:
    """Write `n` scripted kinesthetic demos (seeds seed..seed+n-1) under out_dir/task/, in
    parallel on an episode pool (`workers`/`backend`, see dexforce_core.pool). Failed
    demos are kept, labelled; results are in seed order."""
    check_int("n", n, lo=1, hi=MAX_DEMOS)
    check_int("seed", seed, lo=0, hi=2**31 - 1)
    progress = progress or _noop
    finished = 0

    def done(i: int, row: dict) -> None:
        nonlocal finished
        finished += 1
        progress(finished / n, f"demo {finished}/{n}: {row['outcome']} ({row['reason']})")

    init = (task, variant, str(out_dir))
    with open_pool(_collect_init, init, workers=workers, backend=backend, items=n) as pool:
        rows = pool.map(_collect_one, range(seed, seed + n), on_done=done)
    outcomes = [r["outcome"] for r in rows]
    return {
        "task": task,
        "variant": variant,
        "n": n,
        "succeeded": outcomes.count("success"),
        "outcomes": outcomes,
        "recordings": [r["recording"] for r in rows],
    }


def _collect_init(task: str, variant: str, out_dir: str) -> dict:
    return {"env": TaskEnv(task, variant), "out_dir": out_dir}


def _collect_one(w: dict, seed: int) -> dict:
    """One scripted demo, written where `collect` asked; its file and outcome."""
    env = w["env"]
    ep = kinesthetic_demo(env, seed)
    path = new_recording_file(w["out_dir"], env.info.name, "kinesthetic", seed)
    write_episode(ep, env, path, stage="kinesthetic", seed=seed)
    return {"recording": str(path), "outcome": ep.outcome.label, "reason": ep.outcome.reason}


def replay(
    recording: Path | str,
    out_dir: Path | str,
    *,
    k_f: float = K_F_DEFAULT,
    targets: TargetKind = "force_informed",
    images: bool = False,
    progress: Progress | None = None,
) -> dict:
    """Stage 2: replay a kinesthetic recording's targets with the impedance controller,
    robot only, and record the replay (wrist images when `images`). The replay's force
    fidelity against the demo (`dexforce_core.fidelity.fidelity_report`) goes into its
    metadata (extra "fidelity") and the result. Many recordings at once:
    `pipeline.replay_all`."""
    k_f = check_k_f(k_f)
    choice("targets", targets, TARGET_KINDS)
    progress = progress or _noop
    progress(0.05, f"replaying {Path(recording).name} ({targets}, k_f={k_f:g})")
    result = replay_recording({}, recording, out_dir, k_f=k_f, targets=targets, images=images)
    progress(1.0, f"{result['outcome']}: {result['reason']}")
    return result


def replay_recording(
    envs: dict[tuple[str, str], TaskEnv],
    recording: Path | str,
    out_dir: Path | str,
    *,
    k_f: float,
    targets: TargetKind,
    images: bool,
) -> dict:
    """Replay one recording (arguments already checked) and write the replay under
    `out_dir`; `envs` caches the compiled scenes by (task, variant)."""
    demo = load_demo(recording)
    meta = demo.meta
    key = (meta.task, demo.variant)
    env = envs[key] if key in envs else envs.setdefault(key, TaskEnv(*key))
    if targets == "observed":
        k_f = 0.0  # x_o itself: the motion without the forces
    x_d = force_informed_targets(demo.x_o, demo.f, k_f)
    camera = WristCamera(env.model, env.info.image_size) if images else None
    try:
        ep = replay_targets(env, demo.init, x_d, camera=camera)
    finally:
        if camera is not None:
            camera.close()
    fidelity = fidelity_report(
        Forces.of(demo.arrays, meta.fingers), Forces.of(ep.arrays, ep.fingers)
    )
    path = new_recording_file(out_dir, meta.task, "replay", meta.seed)
    write_episode(
        ep, env, path, stage="replay", seed=meta.seed, source_id=demo.id, k_f=k_f,
        extra={"targets": targets, "fidelity": fidelity},
    )  # fmt: skip
    return {
        "outcome": ep.outcome.label,
        "reason": ep.outcome.reason,
        "recording": str(path),
        "source_id": demo.id,
        "k_f": k_f,
        "targets": targets,
        "images": images,
        "fidelity": fidelity,
    }


def sweep(
    recording: Path | str,
    *,
    workers: int | None = None,
    backend: str | None = None,
    step: float = K_F_STEP,
    progress: Progress | None = None,
) -> dict:
    """The k_f sensitivity sweep on one kinesthetic recording (see pipeline.sweep)."""
    demo = load_demo(recording)
    result = sweep_arrays(
        demo.meta.task,
        demo.init,
        demo.x_o,
        demo.f,
        variant=demo.variant,
        workers=workers,
        backend=backend,
        step=step,
        progress=progress,
        t=demo.arrays["t"],
    )
    return {"task": demo.meta.task, "source_id": demo.id, **result}
