"""`dexforce bench NAME`: run a benchmark and print its figures as JSON on the last line."""

from __future__ import annotations

import argparse
import importlib
import json

BENCHES = {
    "sim": "dexforce_core.bench.sim",
    "recording": "dexforce_core.bench.recording",
    "tasks": "dexforce_core.bench.tasks",
    "learn": "dexforce_core.bench.learn",
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run a benchmark; prints JSON on its last line")
    p.add_argument("name", choices=sorted(BENCHES))
    p.add_argument("--quick", action="store_true", help="smaller sizes (a smoke check, as in CI)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    module = importlib.import_module(BENCHES[args.name])
    result = module.run(**({"quick": True} if args.quick else {}))
    print(json.dumps(result))
    return 0
