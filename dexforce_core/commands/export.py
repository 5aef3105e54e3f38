"""`dexforce export lerobot|zarr`: a task's recordings as a LeRobot or Diffusion Policy dataset."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dexforce_core.kinds import ACTIONS, EXPORT_FORMATS, STAGES, VIDEO_CODECS
from dexforce_core.recording.catalog import LABELS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export",
        help="export a task's recordings as a LeRobot v3.0 or Diffusion Policy zarr dataset",
        description="Selects recordings by their metadata (default: the task's Stage-2 "
        "replays), writes the dataset to a temporary folder and renames it to --out; "
        "prints a JSON summary.",
    )
    p.add_argument("format", choices=EXPORT_FORMATS)
    p.add_argument("--task", required=True)
    p.add_argument("--stage", choices=(*STAGES, "any"), default="replay")
    p.add_argument("--label", choices=LABELS, help="only recordings with this outcome label")
    p.add_argument(
        "--recording", action="append", dest="ids", metavar="ID", help="only this id (repeatable)"
    )
    p.add_argument("--fps", type=int, default=30, help="frames per second kept: 30 or 10")
    p.add_argument("--action", choices=ACTIONS, default="force_informed")
    p.add_argument("--video-codec", choices=VIDEO_CODECS, default="av1")
    p.add_argument("--no-video", action="store_true", help="export without the wrist images")
    p.add_argument("--strict", action="store_true", help="refuse if a recording fails its check")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    p.add_argument("--data-dir", type=Path, default=Path("recordings"))
    p.add_argument("--out", type=Path, required=True, help="the dataset folder (DIR.zarr for zarr)")
    p.set_defaults(func=_export)


def _export(args: argparse.Namespace) -> int:
    from dexforce_core.commands.pipeline import run_with_bar
    from dexforce_core.interop.export import export, select

    stage = None if args.stage == "any" else args.stage
    paths = select(args.data_dir, args.task, stage=stage, label=args.label)
    if args.ids:
        paths = _only(paths, args.ids)
    result = run_with_bar(
        f"export {args.format}",
        export,
        args.format,
        paths,
        args.out,
        fps=args.fps,
        action=args.action,
        images=not args.no_video,
        video_codec=args.video_codec,
        strict=args.strict,
        overwrite=args.overwrite,
    )
    print(json.dumps(result, default=str))
    return 0


def _only(paths: list[Path], ids: list[str]) -> list[Path]:
    from dexforce_core.errors import ConfigError

    by_id = {p.stem: p for p in paths}
    missing = [i for i in ids if i not in by_id]
    if missing:
        raise ConfigError(f"not among the selected recordings: {', '.join(missing)}")
    return [by_id[i] for i in ids]
