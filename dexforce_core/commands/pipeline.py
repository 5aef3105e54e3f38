"""`dexforce tasks | collect | replay | sweep`."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tqdm import tqdm

from dexforce_core.constants import K_F_DEFAULT
from dexforce_core.kinds import TARGET_KINDS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tasks", help="list the registered tasks")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_tasks)

    p = sub.add_parser("collect", help="write N scripted kinesthetic demos (Stage 1)")
    p.add_argument("task")
    p.add_argument("--n", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--variant", default="default")
    p.add_argument("--data-dir", type=Path, default=Path("recordings"))
    p.set_defaults(func=_collect)

    p = sub.add_parser("replay", help="Stage-2 replay of a kinesthetic recording; prints JSON")
    p.add_argument("recording", type=Path)
    p.add_argument("--k-f", type=float, default=K_F_DEFAULT, help="m/N, in [0, 0.05]")
    p.add_argument("--targets", choices=TARGET_KINDS, default="force_informed")
    p.add_argument("--images", action="store_true", help="record wrist-camera images")
    p.add_argument("--data-dir", type=Path, default=Path("recordings"))
    p.set_defaults(func=_replay)

    p = sub.add_parser(
        "sweep", help="k_f sensitivity sweep of a recording; prints [k_min, k_max] JSON"
    )
    p.add_argument("recording", type=Path)
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.set_defaults(func=_sweep)


class Bar:
    def __init__(self, desc: str):
        self.bar = tqdm(
            total=1000, desc=desc, bar_format="{l_bar}{bar}| {elapsed}<{remaining} {postfix}"
        )

    def __call__(self, fraction: float, message: str) -> None:
        self.bar.n = int(fraction * 1000)
        self.bar.set_postfix_str(message[:60])
        self.bar.refresh()

    def close(self) -> None:
        self.bar.close()


def _tasks(args: argparse.Namespace) -> int:
    from dexforce_core.tasks import list_tasks

    infos = list_tasks()
    if args.json:
        print(json.dumps([i.__dict__ for i in infos]))
        return 0
    for i in infos:
        print(
            f"{i.name:18s} fingers={','.join(i.fingers):6s} variants={','.join(i.variants)}\n"
            f"    {i.description}\n    success: {i.success}\n    partial: {i.partial}"
        )
    return 0


def run_with_bar(desc: str, fn: Callable[..., dict], *a: Any, **kw: Any) -> dict:
    """`fn(*a, progress=<a bar>, **kw)`, closing the bar however it ends."""
    bar = Bar(desc)
    try:
        return fn(*a, progress=bar, **kw)
    finally:
        bar.close()


def _collect(args: argparse.Namespace) -> int:
    from dexforce_core.pipeline import collect

    result = run_with_bar(
        f"collect {args.task}",
        collect,
        args.task,
        args.n,
        args.seed,
        args.data_dir,
        variant=args.variant,
    )
    print(
        json.dumps(
            {k: result[k] for k in ("task", "variant", "n", "succeeded")}
            | {"recordings": result["recordings"]}
        )
    )
    return 0


def _replay(args: argparse.Namespace) -> int:
    from dexforce_core.pipeline import replay

    print(
        json.dumps(
            run_with_bar(
                "replay",
                replay,
                args.recording,
                args.data_dir,
                k_f=args.k_f,
                targets=args.targets,
                images=args.images,
            )
        )
    )
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from dexforce_core.pipeline import sweep

    result = run_with_bar("sweep", sweep, args.recording, workers=args.workers)
    print(
        json.dumps(
            {k: v for k, v in result.items() if k != "trials"} | {"trials": len(result["trials"])}
        )
    )
    return 0
