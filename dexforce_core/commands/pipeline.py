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
    add_pool_arguments(p)
    p.set_defaults(func=_collect)

    p = sub.add_parser(
        "replay",
        help="Stage-2 replay of kinesthetic recordings (one, a list, or a task's); prints JSON",
        description="Replay one recording, several, or every kinesthetic recording of "
        "--task (with --label, only those labelled so), in parallel.",
    )
    p.add_argument("recordings", type=Path, nargs="*", metavar="RECORDING")
    p.add_argument("--task", help="replay the kinesthetic recordings of this task")
    p.add_argument(
        "--label",
        help="with --task: only those labelled so (success, partial, failure, unlabelled)",
    )
    p.add_argument("--k-f", type=float, default=K_F_DEFAULT, help="m/N, in [0, 0.05]")
    p.add_argument("--targets", choices=TARGET_KINDS, default="force_informed")
    p.add_argument("--images", action="store_true", help="record wrist-camera images")
    p.add_argument("--data-dir", type=Path, default=Path("recordings"))
    add_pool_arguments(p)
    p.set_defaults(func=_replay)

    p = sub.add_parser(
        "sweep", help="k_f sensitivity sweep of a recording; prints [k_min, k_max] JSON"
    )
    p.add_argument("recording", type=Path)
    add_pool_arguments(p)
    p.set_defaults(func=_sweep)


def add_pool_arguments(p: argparse.ArgumentParser) -> None:
    """Where a command's episodes run (see dexforce_core.pool): --workers, --pool, --ray-address."""
    p.add_argument(
        "--workers", type=int, default=None, help="episodes at once (default: the backend's CPUs)"
    )
    p.add_argument(
        "--pool", default=None, metavar="local|ray",
        help="local processes or Ray (default: $DEXFORCE_POOL, else local)",
    )  # fmt: skip
    p.add_argument(
        "--ray-address", default=None, metavar="auto|HOST:PORT",
        help="with --pool ray: a running cluster (default: start a local one on 127.0.0.1)",
    )  # fmt: skip


def pool_options(args: argparse.Namespace) -> dict[str, Any]:
    """`workers`/`backend` keyword arguments from `add_pool_arguments`, connecting to Ray
    first when asked."""
    from dexforce_core import raycluster
    from dexforce_core.errors import ConfigError

    if args.ray_address is not None:
        if args.pool != "ray":  # the name itself is checked by the pool
            raise ConfigError("--ray-address needs --pool ray")
        raycluster.connect(args.ray_address)
    return {"workers": args.workers, "backend": args.pool}


class Bar:
    def __init__(self, desc: str):
        tqdm.monitor_interval = 0  # no monitor thread: the episode pool forks its workers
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
        **pool_options(args),
    )
    print(
        json.dumps(
            {k: result[k] for k in ("task", "variant", "n", "succeeded")}
            | {"recordings": result["recordings"]}
        )
    )
    return 0


def _replay(args: argparse.Namespace) -> int:
    from dexforce_core.errors import ConfigError
    from dexforce_core.pipeline import replay, replay_all
    from dexforce_core.recording import catalog

    opts = {"k_f": args.k_f, "targets": args.targets, "images": args.images}
    if args.label is not None and args.task is None:
        raise ConfigError("--label needs --task")
    if args.task is None and len(args.recordings) == 1:
        print(json.dumps(run_with_bar("replay", replay, args.recordings[0], args.data_dir, **opts)))
        return 0
    sources = list(args.recordings)
    if args.task is not None:
        sources += catalog.find(args.data_dir, args.task, stage="kinesthetic", label=args.label)
    if not sources:
        raise ConfigError("nothing to replay: give recordings, or --task with recordings of it")
    result = run_with_bar(
        f"replay {len(sources)}", replay_all, sources, args.data_dir, **opts, **pool_options(args)
    )
    print(json.dumps(result))
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from dexforce_core.pipeline import sweep

    result = run_with_bar("sweep", sweep, args.recording, **pool_options(args))
    print(
        json.dumps(
            {k: v for k, v in result.items() if k != "trials"} | {"trials": len(result["trials"])}
        )
    )
    return 0
