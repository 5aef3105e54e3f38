"""Figures like the paper's: outcome bars per policy, k_f permissible ranges per task."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from dexforce_core.control import K_F_DEFAULT  # noqa: E402
from dexforce_core.report.stats import Counts  # noqa: E402

COLORS = {"success": "#2e9e44", "partial": "#f0a030", "failure": "#c83c3c"}


def outcome_bars(
    results: Mapping[str, Counts],
    path: Path | str,
    title: str = "",
    stars: Mapping[str, bool] | None = None,
) -> Path:
    """Stacked success/partial/failure bars per policy (rates), `*` on significant ones."""
    names = list(results)
    fig, ax = plt.subplots(figsize=(1.6 + 1.5 * len(names), 3.8), dpi=120)
    bottom = [0.0] * len(names)
    for label in ("success", "partial", "failure"):
        vals = [getattr(results[n], label) / max(1, results[n].n) for n in names]
        ax.bar(names, vals, bottom=bottom, color=COLORS[label], label=label, width=0.6)
        bottom = [b + v for b, v in zip(bottom, vals, strict=True)]
    for i, n in enumerate(names):
        c = results[n]
        mark = " *" if stars and stars.get(n) else ""
        ax.text(i, 1.02, f"{c.success}/{c.n}{mark}", ha="center", fontsize=9)
    if max(len(n) for n in names) > 10:
        ax.tick_params(axis="x", labelrotation=20)
        for tick in ax.get_xticklabels():
            tick.set_horizontalalignment("right")
    ax.set_ylim(0, 1.24)  # room for the counts and, above them, the legend
    ax.set_ylabel("fraction of rollouts")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=7, ncols=3, frameon=False)
    ax.spines[["top", "right"]].set_visible(False)
    return _save(fig, path)


def kf_ranges(rows: Mapping[str, Mapping[str, float | None]], path: Path | str) -> Path:
    """Horizontal bars of mean [k_min, k_max] per task with std whiskers; the default k_f in red."""
    tasks = [t for t, r in rows.items() if r.get("kf_min_mean") is not None]
    fig, ax = plt.subplots(figsize=(6, 0.5 + 0.45 * max(1, len(tasks))), dpi=120)
    for i, t in enumerate(tasks):
        r = rows[t]
        lo, hi = float(r["kf_min_mean"]), float(r["kf_max_mean"])  # type: ignore[arg-type]
        ax.barh(i, hi - lo, left=lo, height=0.5, color="#4a7fc1")
        ax.errorbar(
            [lo, hi],
            [i, i],
            xerr=[r.get("kf_min_std") or 0, r.get("kf_max_std") or 0],
            fmt="none",
            ecolor="k",
            capsize=3,
            lw=1,
        )
    ax.axvline(K_F_DEFAULT, color="r", lw=1.5, label=f"k_f = {K_F_DEFAULT}")
    ax.set_yticks(range(len(tasks)), tasks)
    ax.set_xlabel("k_f (m/N)")
    ax.set_xlim(0, 0.026)
    ax.legend(fontsize=8, frameon=False)
    ax.spines[["top", "right"]].set_visible(False)
    return _save(fig, path)


def _save(fig: Figure, path: Path | str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
