"""The multi-node start-up probe: every Ray node must see the data dir and run our code.

Jobs read and write recordings by path, so the data dir must be one shared folder
mounted at the same path on every node; and a node running other code would replay
differently. `probe_nodes` writes a one-off file into the data dir, runs a zero-CPU
task pinned to each alive node that reads it back and reports the node's code
fingerprint, and raises ConfigError naming every node that fails.
"""

from __future__ import annotations

import hashlib
import importlib.util
import logging
import secrets
import socket
from pathlib import Path
from typing import Any

from dexforce_core.errors import ConfigError
from dexforce_core.recording.meta import software_version

log = logging.getLogger(__name__)

PACKAGES = ("dexforce_core", "server")
PROBE_TIMEOUT_S = 120.0


def code_fingerprint() -> str:
    """`<version>+<sha256 prefix>` of the source files of the packages jobs run."""
    digest = hashlib.sha256()
    for name in PACKAGES:
        spec = importlib.util.find_spec(name)
        for root in (spec.submodule_search_locations or []) if spec else []:
            for path in sorted(Path(root).rglob("*.py")):
                digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return f"{software_version()}+{digest.hexdigest()[:12]}"


def node_report(probe: str) -> dict[str, Any]:
    """On a node: its host name, the probe file's text as it sees it, its fingerprint."""
    try:
        seen: str | None = Path(probe).read_text()
    except OSError:
        seen = None
    return {"host": socket.gethostname(), "seen": seen, "code": code_fingerprint()}


def problems(reports: dict[str, dict[str, Any]], nonce: str, code: str, data_dir: Path) -> list:
    """What is wrong with each node's report (none when all is well)."""
    out = []
    for node, r in sorted(reports.items()):
        where = f"node {node[:12]} ({r.get('host', '?')})"
        if r.get("seen") != nonce:
            out.append(
                f"{where} cannot see the data dir {data_dir}: put it on a shared filesystem "
                "mounted at the same path on every node"
            )
        if r.get("code") != code:
            out.append(f"{where} runs DexForce {r.get('code')}, this server {code}")
    return out


def probe_nodes(data_dir: Path, timeout_s: float = PROBE_TIMEOUT_S) -> dict[str, dict]:
    """Check every alive node of the connected cluster; returns the reports by node id."""
    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    nonce = secrets.token_hex(16)
    probe = data_dir / f".dexforce-probe-{nonce[:8]}"
    data_dir.mkdir(parents=True, exist_ok=True)
    probe.write_text(nonce)
    task = ray.remote(num_cpus=0, max_retries=0)(node_report)
    try:
        refs = {
            n["NodeID"]: task.options(
                scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False)
            ).remote(str(probe))
            for n in ray.nodes()
            if n.get("Alive")
        }
        try:
            reports = dict(zip(refs, ray.get(list(refs.values()), timeout=timeout_s), strict=True))
        except ray.exceptions.GetTimeoutError:
            raise ConfigError(
                f"a Ray node did not answer the start-up probe in {timeout_s:g} s"
            ) from None
    finally:
        probe.unlink(missing_ok=True)
    found = problems(reports, nonce, code_fingerprint(), data_dir)
    if found:
        raise ConfigError("the Ray cluster cannot run this server's jobs: " + "; ".join(found))
    log.info("Ray probe: %d node(s) see %s and run %s", len(reports), data_dir, code_fingerprint())
    return reports
