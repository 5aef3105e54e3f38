"""Batch Stage 2, the paper's workflow: replay many kinesthetic recordings in parallel.

`replay_all` replays each recording on an episode pool (`dexforce_core.pool`; each
worker keeps its compiled scenes) and reports every recording's outcome, in input
order. A recording that cannot be replayed (unreadable, no initial configuration) or
whose worker crashed is reported with its error; the others go on. `replay_job` is
what the `replay` job runs: one recording (the single replay's result, as the studio's
"Run Stage 2" expects) or many.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from dexforce_core.constants import K_F_DEFAULT
from dexforce_core.control import check_k_f
from dexforce_core.errors import ConfigError
from dexforce_core.kinds import OUTCOMES, TARGET_KINDS, TargetKind
from dexforce_core.pipeline.stages import MAX_DEMOS, Progress, replay, replay_recording
from dexforce_core.pool import open_pool
from dexforce_core.validate import choice

ERROR = "error"
"""The outcome counted for a recording that could not be replayed."""


def replay_all(
    recordings: Sequence[Path | str],
    out_dir: Path | str,
    *,
    k_f: float = K_F_DEFAULT,
    targets: TargetKind = "force_informed",
    images: bool = False,
    workers: int | None = None,
    backend: str | None = None,
    progress: Progress | None = None,
) -> dict:
    """Stage 2 of every recording in `recordings`; see the module docstring.

    Returns {"n", "counts" {success, partial, failure, error}, "succeeded", "replays":
    [per recording: its `replay` result plus "source", or {"source", "outcome": None,
    "error"}], "k_f", "targets", "images", "workers", "backend"}.
    """
    k_f = check_k_f(k_f)
    choice("targets", targets, TARGET_KINDS)
    sources = [str(p) for p in recordings]
    if not 1 <= len(sources) <= MAX_DEMOS:
        raise ConfigError(f"replay_all needs 1 to {MAX_DEMOS} recordings, got {len(sources)}")
    progress = progress or (lambda fraction, message: None)
    items = [(src, str(out_dir), k_f, targets, images) for src in sources]
    rows: list[dict] = [{} for _ in sources]
    with open_pool(_init, (), workers=workers, backend=backend, items=len(items)) as pool:
        index = {pool.submit(_replay_one, item): i for i, item in enumerate(items)}
        for n_done in range(1, len(items) + 1):
            done = pool.next_done()
            i = index[done.ticket]
            rows[i] = {"source": sources[i], **done.value} if done.error is None else {
                "source": sources[i], "outcome": None, "error": _text(done.error)
            }  # fmt: skip
            progress(n_done / len(items), f"{n_done}/{len(items)}: {_said(rows[i])}")
        used = {"workers": pool.workers, "backend": pool.backend}
    counts = Counter(r["outcome"] or ERROR for r in rows)
    return {
        "n": len(rows),
        "counts": {k: counts.get(k, 0) for k in (*OUTCOMES, ERROR)},
        "succeeded": counts.get("success", 0),
        "replays": rows,
        "k_f": k_f,
        "targets": targets,
        "images": images,
        **used,
    }


def replay_job(
    out_dir: Path | str,
    *,
    recording: Path | str | None = None,
    recordings: Sequence[Path | str] | None = None,
    k_f: float = K_F_DEFAULT,
    targets: TargetKind = "force_informed",
    images: bool = False,
    progress: Progress | None = None,
) -> dict:
    """The `replay` job: `recording` (one, `replay`'s result) or `recordings` (many,
    `replay_all`'s result); exactly one of them."""
    if (recording is None) == (recordings is None):
        raise ConfigError("give either one recording or a list of recordings to replay")
    if recording is not None:
        return replay(
            recording, out_dir, k_f=k_f, targets=targets, images=images, progress=progress
        )
    return replay_all(
        recordings or [], out_dir, k_f=k_f, targets=targets, images=images, progress=progress
    )


def _init() -> dict:
    return {}  # compiled scenes by (task, variant), filled as recordings need them


def _replay_one(envs: dict, item: tuple) -> dict:
    source, out_dir, k_f, targets, images = item
    return replay_recording(envs, source, out_dir, k_f=k_f, targets=targets, images=images)


def _text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"[:500]


def _said(row: dict) -> str:
    name = Path(row["source"]).stem
    return f"{name} {row['outcome']}" if row["outcome"] else f"{name} error"
