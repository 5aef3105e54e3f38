"""The README's k_f recommendation table: `recommend` on every task and variant.

For each task (and unscrew_nut ood, flip_box heavy): collect scripted demos until `--n`
succeed (seeds from 0; kept in --data-dir, so a rerun reuses them and is served from the
recommendation cache), then `recommend(task, n, step)`. Draws the force error against
k_f of every task to --plot. Last line: JSON {"task/variant": row}, with the wall time
and the load average around each run.

    python benchmarks/bench_recommend.py [--data-dir DIR] [--n 10] [--step 0.0005]
        [--task slide_cube ...] [--plot docs/force_error.png] [--workers N]
"""

import argparse
import json
import os
import time
from pathlib import Path

from dexforce_core.constants import RECOMMEND_K_F_STEP
from dexforce_core.pipeline import collect, recommend
from dexforce_core.pipeline.recommend import pick_demos
from dexforce_core.report import force_error_curves
from dexforce_core.tasks import task_names

VARIANTS = {"unscrew_nut": ("default", "ood"), "flip_box": ("default", "heavy")}


def demos_for(data_dir: Path, task: str, variant: str, n: int) -> float:
    """Collect until `n` successful demos of the variant exist; returns the seconds spent."""
    t0 = time.perf_counter()
    seed = 0
    while len(pick_demos(data_dir, task, variant, n)) < n and seed < 5 * n:
        missing = n - len(pick_demos(data_dir, task, variant, n))
        collect(task, missing, seed, data_dir, variant=variant)
        seed += missing
    return round(time.perf_counter() - t0, 1)


def row(result: dict) -> dict:
    keys = ("intersection", "centre", "recommended", "fidelity_at_default",
            "fidelity_at_recommended", "excluded", "n_demos", "step", "cached")  # fmt: skip
    out = {k: result[k] for k in keys}
    out["per_demo_best_k_f"] = [d["best_k_f"] for d in result["per_demo"]]
    out["per_demo_range"] = [[d["k_min"], d["k_max"]] for d in result["per_demo"]]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data-dir", type=Path, default=Path("recordings/bench_recommend"))
    ap.add_argument("--n", type=int, default=10)
    ap.add_argument("--step", type=float, default=RECOMMEND_K_F_STEP)
    ap.add_argument("--task", action="append", dest="tasks")
    ap.add_argument("--plot", type=Path, default=Path("docs/force_error.png"))
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    rows, results = {}, {}
    for task in args.tasks or task_names():
        for variant in VARIANTS.get(task, ("default",)):
            name = task if variant == "default" else f"{task}/{variant}"
            collect_s = demos_for(args.data_dir, task, variant, args.n)
            load_before, t0 = os.getloadavg(), time.perf_counter()
            result = recommend(
                task, args.data_dir, n=args.n, step=args.step, variant=variant, workers=args.workers
            )
            results[name] = result
            rows[name] = row(result) | {
                "collect_s": collect_s,
                "recommend_s": round(time.perf_counter() - t0, 1),
                "compute_s": result["seconds"],
                "load_before": [round(x, 2) for x in load_before],
                "load_after": [round(x, 2) for x in os.getloadavg()],
            }
            print(name, json.dumps(rows[name]), flush=True)
    if args.plot:
        force_error_curves(results, args.plot)
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
