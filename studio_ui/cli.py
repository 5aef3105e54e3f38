"""`dexforce studio`: the API server and the studio page in one process, on loopback.

`main` is the console entry point once the studio is installed: the library's CLI
with the server's and the studio's commands added.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "studio",
        help="start the API server and the studio page (viser) on loopback",
        description="Serve the REST API and the browser studio from one process. The "
        "studio page always binds 127.0.0.1; --host only moves the API (which then "
        "needs --token or DEXFORCE_TOKEN).",
    )
    from server.cli import add_server_arguments

    add_server_arguments(p)
    p.add_argument("--viser-port", type=int, default=8080, help="studio page port (default: 8080)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from server.cli import settings_from_args
    from studio_ui.app import create_studio_app

    settings = settings_from_args(args)  # the same checks as `dexforce serve`

    def ready(app) -> None:
        print(f"DexForce Studio page: {app.state.viser_url}", flush=True)
        print(f"DexForce API:         http://{args.host}:{args.port}/docs", flush=True)

    app = create_studio_app(settings, args.viser_port, on_ready=ready)
    # As `dexforce serve`: no proxy headers, the Host check must see what the client sent.
    uvicorn.run(app, host=settings.host, port=settings.port, proxy_headers=False, log_level="info")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """The `dexforce` command with the server's and the studio's subcommands."""
    from dexforce_core.cli import main as core_main
    from server.cli import register as server_register

    return core_main(argv, extra=[server_register, register])


if __name__ == "__main__":
    sys.exit(main())
