"""Policy run folders (`<data_dir>/policies/<run>/`) by their files; no torch needed.

A run folder gets `run.json` when training starts and a checkpoint (`config.json` +
`model.safetensors`, each written to a temp name and renamed) at the first checkpoint
epoch. A training cancelled or failed before that leaves `run.json` alone: such a run
cannot be evaluated, so listings offer only runs that hold a checkpoint.
"""

from __future__ import annotations

from pathlib import Path

RUN_FILE = "run.json"
CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"


def has_checkpoint(run_dir: Path | str) -> bool:
    """Whether `run_dir` holds a complete checkpoint (config and weights)."""
    run_dir = Path(run_dir)
    return (run_dir / CONFIG_FILE).is_file() and (run_dir / WEIGHTS_FILE).is_file()


def trained_runs(policies_dir: Path | str) -> list[str]:
    """Names of the run folders under `policies_dir` that hold a checkpoint, newest first."""
    root = Path(policies_dir)
    if not root.is_dir():
        return []
    runs = [d for d in root.iterdir() if d.is_dir() and not d.name.startswith(".")]
    runs = [d for d in runs if (d / RUN_FILE).is_file() and has_checkpoint(d)]
    return [d.name for d in sorted(runs, key=lambda d: d.stat().st_mtime, reverse=True)]
