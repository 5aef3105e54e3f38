"""The per-task cache of k_f recommendations: `<data_dir>/<task>/recommend.json`.

An entry is keyed by what the recommendation was computed from: the variant, the sweep
step and the demos used (their ids and a digest of what a replay reads from them: t,
x_o, f and the initial configuration), so a demo that is relabelled or annotated keeps
its entry and a demo replaced under the same id does not. The file is rewritten whole,
atomically (a temp file, fsynced, renamed); an unreadable file counts as empty and is
replaced on the next write.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
import uuid
from collections.abc import Sequence
from pathlib import Path

from dexforce_core.pipeline.files import Demo
from dexforce_core.recording.meta import software_version
from dexforce_core.recording.paths import publish

log = logging.getLogger(__name__)

CACHE_NAME = "recommend.json"
CACHE_VERSION = 1
"""Bumped whenever what a recommendation computes changes, so older entries miss."""
MAX_ENTRIES = 16


def cache_file(data_dir: Path | str, task: str) -> Path:
    return Path(data_dir) / task / CACHE_NAME


def demo_digest(demo: Demo) -> str:
    """sha256 over the demo's t, x_o, f (float64 bytes) and initial configuration (JSON)."""
    h = hashlib.sha256()
    for key in ("t", "x_o", "f"):
        h.update(demo.arrays[key].astype("<f8").tobytes())
    h.update(json.dumps(demo.init, sort_keys=True).encode())
    return h.hexdigest()


def cache_key(demos: Sequence[Demo], variant: str, step: float) -> dict:
    """What a recommendation depends on, as JSON data."""
    return {
        "version": CACHE_VERSION,
        "software": software_version(),
        "variant": variant,
        "step": step,
        "demos": [[d.id, demo_digest(d)] for d in demos],
    }


def lookup(data_dir: Path | str, task: str, key: dict) -> dict | None:
    """The cached result for `key`, or None."""
    for entry in _entries(cache_file(data_dir, task)):
        if entry.get("key") == key:
            return entry.get("result")
    return None


def latest(data_dir: Path | str, task: str, variant: str | None = None) -> dict | None:
    """The most recently stored result of `task` (of `variant` when given), or None."""
    entries = [
        e
        for e in _entries(cache_file(data_dir, task))
        if variant is None or e.get("key", {}).get("variant") == variant
    ]
    return max(entries, key=lambda e: e.get("created", 0.0))["result"] if entries else None


def store(data_dir: Path | str, task: str, key: dict, result: dict) -> Path:
    """Add (or replace) the entry for `key`, keeping the newest MAX_ENTRIES; atomic."""
    path = cache_file(data_dir, task)
    entries = [e for e in _entries(path) if e.get("key") != key]
    entries.append({"key": key, "created": time.time(), "result": result})
    entries = sorted(entries, key=lambda e: e.get("created", 0.0))[-MAX_ENTRIES:]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump({"version": CACHE_VERSION, "entries": entries}, fh, allow_nan=False)
            fh.flush()
            os.fsync(fh.fileno())
        publish(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _entries(path: Path) -> list[dict]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return []
    except (OSError, ValueError) as exc:
        log.warning("ignoring the unreadable recommendation cache %s: %s", path, exc)
        return []
    entries = data.get("entries") if isinstance(data, dict) else None
    if not isinstance(entries, list):
        log.warning("ignoring the recommendation cache %s: it has no entry list", path)
        return []
    return [e for e in entries if isinstance(e, dict) and isinstance(e.get("result"), dict)]
