"""`Settings`: how the server binds, where its data lives, and who may change it.

Validated on construction: binding anything but loopback without a token raises
ConfigError, so a misconfigured server refuses to start instead of exposing the
data dir and the job runner to the network.
"""

from __future__ import annotations

import ipaddress
import os
from dataclasses import dataclass, field
from pathlib import Path

from dexforce_core.errors import ConfigError
from dexforce_core.raycluster import check_address
from dexforce_core.validate import check_int, choice

TOKEN_ENV = "DEXFORCE_TOKEN"
LOOPBACK_HOSTS = ("localhost", "127.0.0.1", "::1")
MIB = 1024 * 1024
EXECUTORS = ("local", "ray")


def _env_token() -> str | None:
    return os.environ.get(TOKEN_ENV) or None


def is_loopback(host: str) -> bool:
    """True for `localhost` and loopback IP literals (127.0.0.0/8, ::1)."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class Settings:
    """Server configuration.

    Attributes:
        host: address to bind; loopback by default.
        port: TCP port, 0-65535 (0 = any free port).
        data_dir: where recordings, policies and `studio.sqlite` live.
        token: shared secret required on every state-changing request; defaults to
            the DEXFORCE_TOKEN environment variable. Required for non-loopback hosts.
        extra_hosts: Host header values accepted besides loopback names and `host`
            (e.g. the machine's DNS name when binding 0.0.0.0).
        max_upload_bytes: request body cap (uploads included), bytes.
        max_workers: job worker processes running at once.
        executor: where jobs run: "local" (a process per job) or "ray" (Ray tasks).
        ray_address: with "ray": "auto" or the head's HOST:PORT; None starts a local
            Ray on loopback.
    """

    host: str = "127.0.0.1"
    port: int = 8000
    data_dir: Path = Path("recordings")
    token: str | None = field(default_factory=_env_token, repr=False)
    extra_hosts: tuple[str, ...] = ()
    max_upload_bytes: int = 256 * MIB
    max_workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    executor: str = "local"
    ray_address: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "data_dir", Path(self.data_dir))
        object.__setattr__(self, "extra_hosts", tuple(h.lower() for h in self.extra_hosts))
        if self.token is not None and (not isinstance(self.token, str) or len(self.token) < 8):
            raise ConfigError("token must be a string of at least 8 characters")
        check_int("port", self.port, lo=0, hi=65535)
        check_int("max_upload_bytes", self.max_upload_bytes, lo=1)
        check_int("max_workers", self.max_workers, lo=1)
        choice("executor", self.executor, EXECUTORS)
        if self.ray_address is not None:
            if self.executor != "ray":
                raise ConfigError("ray_address (--ray-address) needs the ray executor")
            check_address(self.ray_address)
        if not is_loopback(self.host) and not self.token:
            raise ConfigError(
                f"refusing to bind {self.host!r} without a token: set --token or "
                f"{TOKEN_ENV}, or bind a loopback address ({', '.join(LOOPBACK_HOSTS)})"
            )

    @property
    def allowed_hosts(self) -> frozenset[str]:
        """Host header names (without port) the server answers to, lower-case."""
        return frozenset((*LOOPBACK_HOSTS, self.host.lower().strip("[]"), *self.extra_hosts))
