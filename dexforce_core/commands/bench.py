"""`dexforce bench NAME`: run a benchmark and print its figures as JSON on the last line."""

from __future__ import annotations

import argparse
import importlib
import json
from pathlib import Path

from dexforce_core.commands.pipeline import add_pool_arguments, pool_options

BENCHES = {
    "sim": "dexforce_core.bench.sim",
    "recording": "dexforce_core.bench.recording",
    "tasks": "dexforce_core.bench.tasks",
    "learn": "dexforce_core.bench.learn",
    "export": "dexforce_core.bench.export",
    "ros2": "dexforce_core.bench.ros2",
    "scale": "dexforce_core.bench.scale",
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run a benchmark; prints JSON on its last line")
    p.add_argument("name", choices=sorted(BENCHES))
    p.add_argument("--quick", action="store_true", help="smaller sizes (a smoke check, as in CI)")
    p.add_argument(
        "--task", action="append", dest="tasks", help="bench tasks: only this task (repeatable)"
    )
    p.add_argument("--n", type=int, help="bench tasks: demos per task (default 30)")
    p.add_argument("--n-sweep", type=int, help="bench tasks: demos swept per task (default 5)")
    p.add_argument("--plot", type=Path, help="bench tasks: also draw the k_f ranges to this PNG")
    p.add_argument(
        "--variant", help="bench tasks: this task variant (e.g. ood) for the tasks that have it"
    )
    add_pool_arguments(p)  # bench tasks: where its episodes run
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    module = importlib.import_module(BENCHES[args.name])
    kwargs: dict = {"quick": True} if args.quick else {}
    if args.name == "tasks":
        kwargs.update(
            {
                k: v
                for k, v in (
                    ("tasks", args.tasks),
                    ("n", args.n),
                    ("n_sweep", args.n_sweep),
                    ("variant", args.variant),
                )
                if v is not None
            }
            | pool_options(args)
        )
    result = module.run(**kwargs)
    if args.name == "tasks" and args.plot:
        from dexforce_core.report import kf_ranges

        kf_ranges(result, args.plot)
    print(json.dumps(result))
    return 0
