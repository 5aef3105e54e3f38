"""What sets the force-error minimum over k_f: a measured decomposition of Eq. 1.

For a few demos per task (the ones bench_recommend.py collected), replay x_f = x_o + k_f f
on a fixed k_f grid whatever the outcome, and on the frames where demo or replay is in
contact measure, along the demo's force (least squares over those frames,
<a, b> = sum_t a(t) . b(t)):

    gain       = <f_replay, f_demo> / <f_demo, f_demo>       the replay's force gain
    commanded  = <F, f_demo> / <f_demo, f_demo>,  F = k_p (x_f - x_c) - k_v xdot_c
               = k_p k_f                                      (x_c = x_o: the naive gain)
                 + k_p <x_o,demo - x_c, f_demo> / <f_demo, f_demo>   (where the tip is)
                 - k_v <xdot_c, f_demo> / <f_demo, f_demo>           (damping)
    transmission = gain - commanded                           (torque limits, the other
                 contacts, dynamics: what the command loses before the sensor)

with x_c and xdot_c the replay's fingertip position and velocity (central differences at
30 Hz). Also the share of contact frames with a finger joint at its torque limit and
the force error (`fidelity.force_error`) at every k_f. Draws the gain against k_p k_f per
task to --plot. Last line: JSON.

    python benchmarks/fidelity_analysis.py [--data-dir DIR] [--demos 3] [--plot PNG]
"""

import argparse
import json
import os
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dexforce_core.constants import K_F_DEFAULT, K_P_DEFAULT, K_V_DEFAULT  # noqa: E402
from dexforce_core.control import force_informed_targets  # noqa: E402
from dexforce_core.errors import ConfigError  # noqa: E402
from dexforce_core.fidelity import Forces, align, fidelity_report, force_error  # noqa: E402
from dexforce_core.hand import TORQUE_LIMIT_NM, in_contact  # noqa: E402
from dexforce_core.pipeline import load_demo, replay_targets  # noqa: E402
from dexforce_core.pipeline.recommend import pick_demos  # noqa: E402
from dexforce_core.tasks import TaskEnv, task_names  # noqa: E402

GRID = [round(0.0005 * i, 4) for i in range(1, 17)]  # 0.0005 .. 0.008 m/N
VARIANTS = {"unscrew_nut": ("default", "ood"), "flip_box": ("default", "heavy")}
CURVE = ("k_f", "gain", "error", "success", "position", "transmission", "torque_limited")


def terms(demo, ep, k_f: float) -> dict:
    """The gain decomposition (module docstring) of one replay against its demo."""
    f_d, f_r, _ = align(Forces.of(demo.arrays, demo.meta.fingers), Forces.of(ep.arrays, ep.fingers))
    n = len(f_d)
    x_d, x_c = demo.x_o[:n], ep.arrays["x_o"][:n]
    v_c = np.gradient(x_c, ep.arrays["t"][:n], axis=0)
    on = in_contact(f_d) | in_contact(f_r)  # (n, fingers)
    norm = float(np.sum(f_d[on] ** 2))

    def along(v: np.ndarray) -> float:
        return float(np.sum(v[on] * f_d[on])) / norm

    tau = np.abs(ep.arrays["tau"][:n])  # (n, 16), joints ff 0-3, mf 4-7, rf 8-11, th 12-15
    cols = {"ff": 0, "mf": 4, "rf": 8, "th": 12}
    at_limit = np.stack(
        [
            np.any(tau[:, cols[f] : cols[f] + 4] >= 0.98 * TORQUE_LIMIT_NM, axis=1)
            for f in ep.fingers
        ],
        axis=1,
    )
    out = {
        "gain": along(f_r),
        "naive": K_P_DEFAULT * k_f,
        "position": K_P_DEFAULT * along(x_d - x_c),
        "damping": -K_V_DEFAULT * along(v_c),
        "torque_limited": float(at_limit[on].mean()),
        "error": force_error(fidelity_report(Forces.of(demo.arrays, demo.meta.fingers),
                                             Forces.of(ep.arrays, ep.fingers))),
        "success": ep.outcome.label == "success",
    }  # fmt: skip
    out["transmission"] = out["gain"] - out["naive"] - out["position"] - out["damping"]
    return out


def task_rows(data_dir: Path, task: str, variant: str, n_demos: int) -> dict:
    env = TaskEnv(task, variant)
    per_k: dict[float, list[dict]] = {k: [] for k in GRID + [K_F_DEFAULT]}
    for path in pick_demos(data_dir, task, variant, n_demos):
        demo = load_demo(path)
        for k in per_k:
            ep = replay_targets(env, demo.init, force_informed_targets(demo.x_o, demo.f, k))
            try:
                per_k[k].append(terms(demo, ep, k))
            except ConfigError:  # a replay that stopped early (diverged) is not compared
                continue
    med = {
        k: {key: float(np.median([r[key] for r in rows])) for key in rows[0]}
        | {"success": sum(r["success"] for r in rows), "n": len(rows)}
        for k, rows in per_k.items()
        if rows
    }
    errs = {k: m["error"] for k, m in med.items() if k in GRID}
    ks = np.array([k for k in GRID if k in med])
    k_star = min(errs, key=errs.get)
    gains = np.array([med[k]["gain"] for k in ks])
    k_gain_1 = float(np.interp(1.0, gains, ks)) if np.all(np.diff(gains) > 0) else None
    inv = min(med, key=lambda k: abs(k - 1 / K_P_DEFAULT))
    return {
        "n_demos": max(len(rows) for rows in per_k.values()),
        "k_star": k_star,
        "error_min": round(errs[k_star], 3),
        "error_at_default": round(med[K_F_DEFAULT]["error"], 3),
        "k_gain_1": None if k_gain_1 is None else round(k_gain_1, 5),
        "at_inv_kp": {"k_f": inv, **{k: round(v, 3) for k, v in med[inv].items()}},
        "at_default": {k: round(v, 3) for k, v in med[K_F_DEFAULT].items()},
        "curve_columns": list(CURVE),
        "curve": [[k, *(round(med[k][c], 4) for c in CURVE[1:])] for k in ks.tolist()],
    }  # fmt: skip


def plot(rows: dict, path: Path) -> None:
    names = list(rows)
    cols = 4
    fig, axes = plt.subplots(
        -(-len(names) // cols), cols, figsize=(13, 5.4), dpi=120, squeeze=False
    )
    for ax, name in zip(axes.ravel(), names, strict=False):
        curve = rows[name]["curve"]
        naive = [K_P_DEFAULT * c[0] for c in curve]
        ax.plot(naive, [c[1] for c in curve], "o-", ms=2.5, color="#4a7fc1", label="measured gain")
        ax.plot(naive, naive, color="0.5", lw=1, ls="--", label="k_p k_f (x_c = x_o)")
        ax.axhline(1.0, color="0.7", lw=0.8)
        ax.axvline(K_P_DEFAULT * K_F_DEFAULT, color="r", lw=1, label="k_f = 0.0045")
        ax.axvline(K_P_DEFAULT * rows[name]["k_star"], color="#2e9e44", lw=1.2, ls=":",
                   label="force-error minimum")  # fmt: skip
        ax.set_title(name, fontsize=8)
        ax.set_xlabel("k_p k_f", fontsize=7)
        ax.set_ylabel("<f_replay, f_demo> / <f_demo, f_demo>", fontsize=6)
        ax.tick_params(labelsize=6)
        ax.spines[["top", "right"]].set_visible(False)
    for ax in axes.ravel()[len(names) :]:
        ax.set_visible(False)
    axes[0, 0].legend(fontsize=6, frameon=False)
    fig.tight_layout()
    fig.savefig(path)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data-dir", type=Path, default=Path("recordings/bench_recommend"))
    ap.add_argument("--demos", type=int, default=3)
    ap.add_argument("--task", action="append", dest="tasks")
    ap.add_argument("--plot", type=Path, default=Path("docs/force_gain.png"))
    args = ap.parse_args()
    rows = {}
    for task in args.tasks or task_names():
        for variant in VARIANTS.get(task, ("default",)):
            name = task if variant == "default" else f"{task}/{variant}"
            t0, load = time.perf_counter(), os.getloadavg()
            rows[name] = task_rows(args.data_dir, task, variant, args.demos)
            rows[name]["seconds"] = round(time.perf_counter() - t0, 1)
            rows[name]["load_before"] = [round(x, 2) for x in load]
            print(
                name, json.dumps({k: v for k, v in rows[name].items() if k != "curve"}), flush=True
            )
    plot(rows, args.plot)
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
