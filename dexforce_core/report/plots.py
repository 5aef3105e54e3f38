"""Figures like the paper's: outcome bars per policy, k_f permissible ranges per task, and
the force error of replays against k_f per task."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from dexforce_core.constants import K_P_DEFAULT  # noqa: E402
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


def force_error_curves(results: Mapping[str, Mapping], path: Path | str) -> Path:
    """One panel per task: the median relative force error of the replays against k_f
    (quartile band, filled dots where every swept demo succeeded), the ranges'
    intersection shaded, 0.0045 (red), 1/k_p (grey) and the recommendation (green).
    `results` maps a title to a `pipeline.recommend` result."""
    names = list(results)
    cols = min(4, max(1, len(names)))
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols, 2.7 * rows), dpi=120, squeeze=False)
    for ax, name in zip(axes.ravel(), names, strict=False):
        _error_panel(ax, name, results[name])
    for ax in axes.ravel()[len(names) :]:
        ax.set_visible(False)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncols=len(labels), fontsize=7, frameon=False)
    return _save(fig, path, rect=(0, 0.05, 1, 1))  # room for the legend below


def _error_panel(ax: Axes, name: str, r: Mapping) -> None:
    curve = [row for row in r["curve"] if row[1] is not None]
    k = [row[0] for row in curve]
    ax.fill_between(k, [c[2] for c in curve], [c[3] for c in curve], color="#4a7fc1", alpha=0.25)
    ax.plot(k, [c[1] for c in curve], color="#4a7fc1", lw=1.2, label="median force error")
    all_ok = [c for c in curve if c[5] == c[4]]
    ax.plot([c[0] for c in all_ok], [c[1] for c in all_ok], "o", color="#4a7fc1", ms=2.5)
    if r.get("intersection"):
        ax.axvspan(*r["intersection"], color="#2e9e44", alpha=0.12, label="ranges' intersection")
    ax.axvline(K_F_DEFAULT, color="r", lw=1, label=f"k_f = {K_F_DEFAULT}")
    ax.axvline(1 / K_P_DEFAULT, color="0.4", lw=1, ls="--", label="1 / k_p")
    if r.get("recommended") is not None:
        ax.axvline(r["recommended"], color="#2e9e44", lw=1.5, ls=":", label="recommended")
    ax.set_title(f"{name} ({r['n_demos']} demos)", fontsize=8)
    ax.set_xlabel("k_f (m/N)", fontsize=7)
    ax.set_ylabel("|f_replay - f_demo| / |f_demo| (RMS)", fontsize=6)
    ax.set_ylim(bottom=0)
    ax.tick_params(labelsize=6)
    ax.spines[["top", "right"]].set_visible(False)


def _save(
    fig: Figure, path: Path | str, rect: tuple[float, float, float, float] = (0, 0, 1, 1)
) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout(rect=rect)
    fig.savefig(path)
    plt.close(fig)
    return path
