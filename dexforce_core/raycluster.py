"""Connecting this process to Ray: a local cluster on loopback, or a running one by address.

Ray's dashboard, job API, client port and GCS run arbitrary code for whoever can reach
them, by design (CVE-2023-48022, "ShadowRay"). So a local start here:

- starts no dashboard, job API or client server (`include_dashboard=False`: Ray still
  runs its API-server process, loading only the usage-stats module and no frontend;
  usage stats are turned off, `RAY_USAGE_STATS_ENABLED=0`);
- turns Ray's token authentication on (`RAY_AUTH_MODE=token`) with a fresh random token
  in `RAY_AUTH_TOKEN`, which only this process and the Ray processes it starts inherit;
- keeps every listener on 127.0.0.1: on Linux Ray binds gcs_server, raylet and the
  workers to all interfaces by default; its single-machine mode
  (`RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`, read when `ray` is first imported) binds them
  to loopback (tests/server/test_ray_server.py checks every listening socket).

`connect(address)` joins a running cluster instead ("auto", or the head's HOST:PORT);
token mode stays on unless the caller's environment already says otherwise, so the
cluster's token (`RAY_AUTH_TOKEN`, or ~/.ray/auth_token as `ray get-auth-token` writes
it) is required. Nothing a user sends reaches Ray as code: callers pass functions of
this package and validated values only, never entrypoints or runtime environments.
"""

from __future__ import annotations

import logging
import os
import re
import secrets
import sys
from typing import Any

from dexforce_core.errors import ConfigError

log = logging.getLogger(__name__)

AUTO = "auto"
LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
AUTH_MODE_ENV = "RAY_AUTH_MODE"
AUTH_TOKEN_ENV = "RAY_AUTH_TOKEN"
USAGE_STATS_ENV = "RAY_USAGE_STATS_ENABLED"
OBJECT_STORE_BYTES = 256 * 1024 * 1024
"""Object store of a local start: episodes pass small arguments and results."""
_ADDRESS = re.compile(r"^(auto|[A-Za-z0-9.\-]{1,253}:\d{1,5}|\[[0-9A-Fa-f:]+\]:\d{1,5})$")


def check_address(address: str) -> str:
    """`address` if it is "auto" or HOST:PORT, else ConfigError saying what is allowed."""
    if not isinstance(address, str) or not _ADDRESS.match(address):
        raise ConfigError(
            f"Ray address {address!r} is not valid; allowed: 'auto' or the head's HOST:PORT "
            "(e.g. 10.0.0.5:6379)"
        )
    if address != AUTO and not 0 < int(address.rsplit(":", 1)[1]) < 65536:
        raise ConfigError(f"Ray address {address!r}: the port must be in 1-65535")
    return address


def _ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "the Ray backend needs Ray: install the [ray] extra "
            "(pip install 'dexforce-studio[ray]')"
        ) from None
    return ray


def is_connected() -> bool:
    """Whether this process is a Ray driver or worker (without importing Ray)."""
    return "ray" in sys.modules and bool(sys.modules["ray"].is_initialized())


def in_worker() -> bool:
    """Whether this process is a Ray worker (running a task), not a driver."""
    if not is_connected():
        return False
    ray = sys.modules["ray"]
    return ray.get_runtime_context().worker.mode == ray.WORKER_MODE


def connect(
    address: str | None = None, *, num_cpus: int | None = None, log_to_driver: bool = True
) -> bool:
    """Make this process a Ray driver; returns True if this call started a local cluster.

    `address` None starts a local cluster (loopback only, no dashboard, token auth; see
    the module docstring) with `num_cpus` CPUs (default: the CPUs this process may use);
    "auto" or HOST:PORT joins a running one. A process already connected stays as it is.
    """
    if is_connected():
        return False
    if address is not None:
        check_address(address)
        os.environ.setdefault(AUTH_MODE_ENV, "token")
        os.environ.setdefault(USAGE_STATS_ENV, "0")
        _ray().init(address=address, log_to_driver=log_to_driver)
        return False
    if "ray" not in sys.modules:
        os.environ[LOOPBACK_ENV] = "0"
    elif os.environ.get(LOOPBACK_ENV) != "0":
        raise ConfigError(
            "Ray was imported before DexForce could keep it on loopback; "
            f"set {LOOPBACK_ENV}=0 before starting, or connect to a cluster by address"
        )
    os.environ[AUTH_MODE_ENV] = "token"
    os.environ.setdefault(AUTH_TOKEN_ENV, secrets.token_hex(32))
    os.environ[USAGE_STATS_ENV] = "0"
    from dexforce_core.pool import local_cpus  # a pool module import would be circular

    _ray().init(
        num_cpus=num_cpus or local_cpus(),
        include_dashboard=False,
        object_store_memory=OBJECT_STORE_BYTES,
        log_to_driver=log_to_driver,
    )
    log.info("started a local Ray cluster on 127.0.0.1 (%s CPUs)", cluster_cpus())
    return True


def cluster_cpus() -> int:
    """The CPUs of the connected cluster (at least 1)."""
    return max(1, int(_ray().cluster_resources().get("CPU", 1)))


def shutdown() -> None:
    """Disconnect; a cluster this process started stops with it."""
    if is_connected():
        _ray().shutdown()
