"""`dexforce serve`: the headless API server (automation, CI).

Registered on the library's CLI by the console entry point:
`dexforce_core.cli.main(argv, extra=[server.cli.register])`.
"""

from __future__ import annotations

import argparse
import logging

from dexforce_core.validate import finite_float
from server.settings import EXECUTORS, MIB, TOKEN_ENV, Settings

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="run the REST API server (OpenAPI at /docs)")
    add_server_arguments(p)
    p.set_defaults(func=serve)


def add_server_arguments(p: argparse.ArgumentParser) -> None:
    """The API server's options, shared by `dexforce serve` and `dexforce studio`."""
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="TCP port (default 8000)")
    p.add_argument("--data-dir", default="recordings", help="recordings and job database")
    p.add_argument(
        "--token", default=None, help=f"token for state-changing requests (or {TOKEN_ENV})"
    )
    p.add_argument(
        "--allow-host", action="append", default=[], metavar="NAME",
        help="extra Host header name to accept (repeatable), e.g. this machine's DNS name",
    )  # fmt: skip
    p.add_argument("--max-upload-mb", type=float, default=256.0, help="request body cap (MiB)")
    p.add_argument("--workers", type=int, default=None, help="job worker processes at once")
    p.add_argument(
        "--executor", choices=EXECUTORS, default="local",
        help="where jobs run: a local process each, or Ray tasks (default: local)",
    )  # fmt: skip
    p.add_argument(
        "--ray-address", default=None, metavar="auto|HOST:PORT",
        help="with --executor ray: a running cluster (default: start a local Ray on 127.0.0.1)",
    )  # fmt: skip


def settings_from_args(args: argparse.Namespace) -> Settings:
    """Settings from parsed `serve` arguments (ConfigError when they are unsafe or invalid)."""
    kwargs = {
        "host": args.host,
        "port": args.port,
        "data_dir": args.data_dir,
        "extra_hosts": tuple(args.allow_host),
        "max_upload_bytes": int(finite_float("--max-upload-mb", args.max_upload_mb, lo=1e-3) * MIB),
        "executor": args.executor,
        "ray_address": args.ray_address,
    }
    if args.token is not None:
        kwargs["token"] = args.token
    if args.workers is not None:
        kwargs["max_workers"] = args.workers
    return Settings(**kwargs)


def serve(args: argparse.Namespace) -> int:
    import uvicorn

    from server.app import create_app
    from server.live_task import TaskLiveAdapter
    from server.services import build_services

    settings = settings_from_args(args)
    services = build_services(settings, live_adapter=TaskLiveAdapter)
    app = create_app(settings, services=services)
    log.info(
        "DexForce Studio API on http://%s:%d/docs (data: %s)",
        settings.host,
        settings.port,
        settings.data_dir,
    )
    # No proxy headers: the Host check must see what the client sent, and X-Forwarded-*
    # from an untrusted peer must not change the client address.
    uvicorn.run(app, host=settings.host, port=settings.port, proxy_headers=False, log_level="info")
    return 0
