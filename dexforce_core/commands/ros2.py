"""`dexforce import` (a ROS 2 bag -> a recording) and `dexforce targets` (x_f -> ROS 2)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dexforce_core.commands.pipeline import run_with_bar
from dexforce_core.constants import K_F_DEFAULT
from dexforce_core.errors import ConfigError
from dexforce_core.interop.ros2_map import TARGET_TOPIC
from dexforce_core.kinds import IMPORT_STAGES, ROS2_PRESETS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "import",
        help="import a real-robot ROS 2 bag (MCAP file or rosbag2 folder) as a recording",
        description="Map a ROS 2 bag of a real Allegro hand onto the studio's hand and write "
        "a recording (prints a JSON summary). Give a map (JSON), a preset, or both (the "
        "map then overrides the preset).",
    )
    p.add_argument("file", type=Path, help="a ROS 2 .mcap file or a rosbag2 folder")
    p.add_argument("--map", type=Path, help="the map (JSON): topics, joints, sensor mounts")
    p.add_argument("--preset", choices=ROS2_PRESETS, help="a driver's names (see README)")
    p.add_argument("--task", help="the sim task the demo shows (needed to replay it in sim)")
    p.add_argument("--variant", default="default", help="the task's variant")
    p.add_argument("--stage", choices=IMPORT_STAGES, default=IMPORT_STAGES[0])
    p.add_argument("--source-id", help="replay: the id of the demo whose targets were replayed")
    p.add_argument("--data-dir", type=Path, default=Path("recordings"))
    p.set_defaults(func=_import)

    p = sub.add_parser(
        "targets",
        help="write a recording's force-informed targets x_f for the real robot (MCAP or CSV)",
        description="x_f = x_o + k_f f per finger at the recording's rate, in the hand's "
        "base (palm link) frame: a ROS 2 MCAP with a geometry_msgs/msg/PointStamped topic "
        "per finger, or a CSV (by the suffix of --out).",
    )
    p.add_argument("recording", type=Path)
    p.add_argument("--k-f", type=float, default=K_F_DEFAULT, help="m/N, in [0, 0.05]")
    p.add_argument("--out", type=Path, required=True, help="FILE.mcap or FILE.csv")
    p.add_argument("--frame-id", help="frame of the points (default: the map's palm frame)")
    p.add_argument(
        "--topic-prefix",
        default=TARGET_TOPIC.rsplit("/", 1)[0],
        help="topics are PREFIX/<finger> (default %(default)s)",
    )
    p.add_argument("--no-trim", action="store_true", help="ignore the recording's trim")
    p.set_defaults(func=_targets)


def _import(args: argparse.Namespace) -> int:
    from dexforce_core.interop.ros2_import import import_bag

    if args.map is None and args.preset is None:
        raise ConfigError(f"give --map MAP.json or --preset ({', '.join(ROS2_PRESETS)})")
    result = run_with_bar(
        f"import {args.file.name}",
        import_bag,
        args.file,
        args.data_dir,
        map=args.map,
        preset=args.preset,
        task=args.task,
        stage=args.stage,
        variant=args.variant,
        source_id=args.source_id,
    )
    print(json.dumps(result))
    return 0


def _targets(args: argparse.Namespace) -> int:
    from dexforce_core.interop.ros2_targets import write_targets

    result = write_targets(
        args.recording,
        args.out,
        args.k_f,
        frame_id=args.frame_id,
        topic_prefix=args.topic_prefix,
        trim=not args.no_trim,
    )
    print(json.dumps(result))
    return 0
