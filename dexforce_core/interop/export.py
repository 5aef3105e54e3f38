"""Export recordings as a dataset other tools read: LeRobot v3.0 or Diffusion Policy zarr.

`export` is what the CLI (`dexforce export`) and the server's `export` job call. It checks
the whole selection first (`episodes.plan`: nothing is written for a selection that
cannot export), writes into a hidden temporary folder and renames it into place
(`output.staged_folder`), so an interrupted export leaves nothing that looks finished.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from dexforce_core.errors import ConfigError, NotFoundError
from dexforce_core.interop.episodes import ExportCfg, plan
from dexforce_core.interop.output import check_out, staged_folder
from dexforce_core.kinds import EXPORT_FORMATS, VIDEO_CODECS, Action, ExportFormat, VideoCodec
from dexforce_core.recording import catalog
from dexforce_core.validate import choice

log = logging.getLogger(__name__)

Progress = Callable[[float, str], None]
_CHECKED = 0.05  # progress once the selection is checked


def select(
    data_dir: Path | str, task: str, *, stage: str | None = "replay", label: str | None = None
) -> list[Path]:
    """The recordings of `task` whose metadata matches `stage` and `label` (None: any).

    Raises:
        ConfigError: unknown stage or label, or no recording matches (the filter is named).
    """
    found = catalog.find(data_dir, task, stage=stage, label=label)
    if not found:
        raise ConfigError(
            f"no recordings of task {task!r} with stage={stage or 'any'}, "
            f"label={label or 'any'} under {data_dir}: nothing to export"
        )
    return found


def task_text(task: str) -> str:
    """The task's description (LeRobot's task string), or its name if it is not registered."""
    from dexforce_core.tasks import get_task

    try:
        return get_task(task).info.description
    except NotFoundError:
        return task


def export(
    format: ExportFormat,
    recordings: Sequence[Path | str],
    out: Path | str,
    *,
    fps: int = 30,
    action: Action = "force_informed",
    images: bool = True,
    video_codec: VideoCodec = "av1",
    strict: bool = False,
    overwrite: bool = False,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Write `recordings` as one dataset at `out` (a folder; `DIR.zarr` for zarr).

    Args:
        format: "lerobot" or "zarr".
        recordings: the recording files, in episode order.
        fps: frames per second kept (a divisor of the recordings' 30 Hz, e.g. 30 or 10).
        action: "force_informed" (x_f) or "observed" (the next x_o).
        images: export the wrist images (LeRobot video, zarr `data/img`).
        video_codec: "av1" or "h264" (LeRobot video).
        strict: refuse the export if a recording fails its integrity check (else it is
            skipped and listed under "skipped").
        overwrite: replace an existing `out` (only once the new export is complete).
        progress: called with (fraction, message), monotone, ending at 1.0.

    Returns:
        {"format", "out", "episodes", "frames", "fps", "size_bytes", "skipped": [...]}.

    Raises:
        ConfigError: bad arguments, `out` exists without `overwrite`, or a selection that
            cannot form a dataset (see `episodes.plan`).
        RecordingError: with `strict`, recordings failing their integrity check.
        MissingDependencyError: the `export` extra is not installed.
    """
    choice("export format", format, EXPORT_FORMATS)
    choice("video codec", video_codec, VIDEO_CODECS)
    cfg = ExportCfg(fps=fps, action=action, images=images)
    out = check_out(Path(out), overwrite)  # before reading anything
    checked = plan([Path(p) for p in recordings], cfg, strict=strict)
    report = progress or (lambda fraction, message: None)
    report(_CHECKED, f"checked {len(checked.sources)} recording(s)")

    def sub(fraction: float, message: str) -> None:
        report(_CHECKED + (1.0 - _CHECKED) * min(fraction, 0.999), message)

    with staged_folder(out, overwrite=overwrite) as folder:
        if format == "lerobot":
            from dexforce_core.interop.lerobot import write_lerobot

            text = task_text(checked.task)
            summary = write_lerobot(
                checked, cfg, folder, task_text=text, codec=video_codec, progress=sub
            )
        else:
            from dexforce_core.interop.dp_zarr import write_zarr

            summary = write_zarr(checked, cfg, folder, progress=sub)
    size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    skipped = [{"recording": str(p), "reason": why} for p, why in checked.skipped]
    report(1.0, f"exported {summary['episodes']} episode(s) to {out.name}")
    return {**summary, "out": out, "size_bytes": size, "skipped": skipped}
