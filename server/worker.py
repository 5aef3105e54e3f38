"""The code that runs inside a job's worker process (see `server.executor`).

Kept free of FastAPI and SQLite so a spawned worker (or a Ray worker, see
`server.ray_executor`) imports little before the job's own function. Messages sent to
the parent over the pipe, all picklable and small: ("progress", fraction, message),
then ("result", json_dict) or ("error", message).
"""

from __future__ import annotations

import dataclasses
import importlib
import logging
import math
import os
import time
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import PurePath
from typing import Any

from dexforce_core.errors import DexForceError

log = logging.getLogger(__name__)

PROGRESS_INTERVAL_S = 0.05
"""Progress is sent at most this often (the last one before the end always is)."""


def resolve(fn_path: str) -> Callable[..., Any]:
    """The callable named `package.module:function`; ImportError/AttributeError if absent."""
    module_name, _, attr = fn_path.partition(":")
    return getattr(importlib.import_module(module_name), attr)


def worker_main(conn: Connection, fn_path: str, kwargs: dict[str, Any]) -> None:
    """Process entry: run the job function and send its outcome over `conn`."""
    if hasattr(os, "setpgrp"):
        os.setpgrp()  # lead a process group so cancel also stops the job's own children
    try:
        conn.send(run_job(fn_path, kwargs, throttled(lambda f, m: conn.send(("progress", f, m)))))
    finally:
        conn.close()


def throttled(send: Callable[[float, str], None]) -> Callable[..., None]:
    """A job's `progress(fraction, message)`: clamped to [0, 1], sent to `send` at most
    every PROGRESS_INTERVAL_S (the end, fraction 1, always)."""
    last = 0.0

    def progress(fraction: float, message: str = "") -> None:
        nonlocal last
        now = time.monotonic()
        if now - last < PROGRESS_INTERVAL_S and fraction < 1.0:
            return
        last = now
        f = float(fraction) if math.isfinite(float(fraction)) else 0.0
        send(min(max(f, 0.0), 1.0), str(message)[:500])

    return progress


def run_job(fn_path: str, kwargs: dict[str, Any], progress: Callable[..., None]) -> tuple[str, Any]:
    """Run `fn_path(**kwargs, progress=progress)`: ("result", JSON dict) or ("error", text).

    Every executor runs jobs through this, so a job's result and its failure message
    read the same wherever it ran."""
    logging.basicConfig(level=logging.INFO, format="%(levelname)s job %(name)s: %(message)s")
    try:
        try:
            fn = resolve(fn_path)
        except (ImportError, AttributeError) as exc:
            raise DexForceError(
                f"{fn_path} is not available in this installation ({exc})"
            ) from None
        result = fn(**kwargs, progress=progress)
        return "result", jsonable(result if isinstance(result, dict) else {"value": result})
    except DexForceError as exc:
        return "error", f"{type(exc).__name__}: {exc}"
    except BaseException as exc:  # report everything, including SystemExit from a job
        log.exception("job %s raised", fn_path)
        return "error", f"{type(exc).__name__}: {exc}"[:2000]


def jsonable(value: Any) -> Any:
    """`value` as plain JSON data: paths -> str, numpy -> lists/numbers, NaN/Inf -> None."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [jsonable(v) for v in value]
    if isinstance(value, PurePath):
        return str(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return jsonable(dataclasses.asdict(value))
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return jsonable(value.tolist())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, str | int | bool):
        return value
    return str(value)
