"""The `dexforce` command line: one parser, subcommands registered by the modules that own them.

Each command module exposes `register(subparsers)`, which adds its parser and sets
`func` (a callable taking the parsed args and returning an exit code). Layers above
the library (`server`, `studio_ui`) add their own commands through `extra`.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Callable, Sequence

from dexforce_core.errors import DexForceError

# Modules of the library that contribute subcommands, in help order.
COMMAND_MODULES = (
    "dexforce_core.commands.pipeline",
    "dexforce_core.commands.recommend",
    "dexforce_core.commands.learn",
    "dexforce_core.commands.export",
    "dexforce_core.commands.ros2",
    "dexforce_core.commands.bench",
)

Registrar = Callable[[argparse._SubParsersAction], None]


def build_parser(extra: Sequence[Registrar] = ()) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dexforce",
        description="DexForce Studio: force-informed dexterous demonstrations in simulation.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    for registrar in extra:
        registrar(sub)
    return parser


def main(argv: Sequence[str] | None = None, extra: Sequence[Registrar] = ()) -> int:
    parser = build_parser(extra)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except DexForceError as exc:
        print(f"dexforce: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dexforce: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
