"""A training run's loss history: `metrics.json` and the loss curve `loss.png`.

`metrics.json` is `{"epochs": [{"epoch": 1, "loss": ..., "lr": ..., "seconds": ...}, ...]}`,
one row per finished epoch, rewritten with each checkpoint.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from dexforce_core.errors import ConfigError

METRICS_FILE = "metrics.json"
PLOT_FILE = "loss.png"


def read_history(directory: str | Path) -> list[dict]:
    """Per-epoch rows of `metrics.json` in `directory` (empty when there is none)."""
    path = Path(directory) / METRICS_FILE
    if not path.is_file():
        return []
    try:
        rows = json.loads(path.read_text())["epochs"]
    except (OSError, KeyError, TypeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path} is unreadable: {exc}") from None
    return list(rows)


def write_history(directory: str | Path, history: list[dict]) -> None:
    """Write `metrics.json` (atomically) and the loss curve PNG into `directory`."""
    directory = Path(directory)
    tmp = directory / f".{METRICS_FILE}.tmp"
    tmp.write_text(json.dumps({"epochs": history}, indent=2) + "\n")
    os.replace(tmp, directory / METRICS_FILE)
    if history:
        plot_loss(history, directory / PLOT_FILE)


def plot_loss(history: list[dict], path: str | Path) -> None:
    """Training loss per epoch on a log axis, saved as PNG (Agg canvas; no pyplot state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot([r["epoch"] for r in history], [r["loss"] for r in history], marker=".")
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("training loss (noise MSE)")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, format="png")
