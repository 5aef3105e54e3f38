"""The paper's Q1/Q2 on slide_cube with state observations, on this machine's CPU.

50 scripted demos -> Stage-2 replays (k_f 0.0045) -> policies for
  state_ft + force_informed, state_ft + observed (Q1),
  state_contact + force_informed, state + force_informed (Q2)
-> 30 closed-loop rollouts each from fixed seeds -> counts, Fisher's test vs `state`,
a plot, and the wall time of each step. Last line: JSON.

    python benchmarks/bench_policies.py [--data-dir DIR] [--demos 50] [--epochs 150] [--n 30]
        [--no-goal]
"""

import argparse
import json
import time
from pathlib import Path

from dexforce_core.learn.runs import evaluate, train_policy
from dexforce_core.pipeline import collect, replay
from dexforce_core.recording import catalog
from dexforce_core.report import Counts, compare_to_baseline, outcome_bars

VARIANTS = [
    ("state_ft", "force_informed"),
    ("state_ft", "observed"),
    ("state_contact", "force_informed"),
    ("state", "force_informed"),
]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data-dir", type=Path, default=Path("recordings/bench_policies"))
    ap.add_argument("--task", default="slide_cube")
    ap.add_argument("--demos", type=int, default=50)
    ap.add_argument("--epochs", type=int, default=150)
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--size", default="small")
    ap.add_argument(
        "--threads", type=int, default=1, help="torch threads (1 is fastest on a busy CPU)"
    )
    ap.add_argument(
        "--no-goal",
        dest="goal",
        action="store_false",
        help="hide the goal marker from the state observations (the pre-goal setup)",
    )
    args = ap.parse_args()
    timings, out = {}, {}
    t0 = time.perf_counter()
    paths = [str(p) for p in catalog.find(args.data_dir, args.task, stage="replay")]
    if not paths:  # make the data once; a rerun trains and evaluates on the same demos
        demos = collect(args.task, args.demos, 0, args.data_dir)
        pairs = zip(demos["recordings"], demos["outcomes"], strict=True)
        good = [p for p, o in pairs if o == "success"]
        replays = [replay(p, args.data_dir) for p in good]
        paths = [r["recording"] for r in replays if r["outcome"] == "success"]
    timings["data_s"] = round(time.perf_counter() - t0, 1)
    results = {}
    for obs, act in VARIANTS:
        name = f"{obs}+{act}"
        run = args.data_dir / "policies" / name.replace("+", "-")
        t = time.perf_counter()
        train_policy(
            paths,
            run,
            observation=obs,
            action=act,
            epochs=args.epochs,
            size=args.size,
            threads=args.threads,
            goal=args.goal,
            resume=(run / "model.safetensors").exists(),
        )
        timings[f"train_{name}_s"] = round(time.perf_counter() - t, 1)
        t = time.perf_counter()
        ev = evaluate(run, args.data_dir, n=args.n)
        timings[f"eval_{name}_s"] = round(time.perf_counter() - t, 1)
        results[name] = Counts(ev["success"], ev["partial"], ev["failure"])
        out[name] = {k: ev[k] for k in ("success", "partial", "failure")}
        print(name, out[name], flush=True)
    fisher = compare_to_baseline(
        {k: v for k, v in results.items() if "observed" not in k}, "state+force_informed"
    )
    q1_runs = ("state_ft+force_informed", "state_ft+observed")
    q1 = compare_to_baseline({k: results[k] for k in q1_runs}, "state_ft+observed")
    title = f"{args.task}: {args.n} rollouts each"
    stars = {k: v["significant"] for k, v in fisher.items()}
    plot = outcome_bars(results, args.data_dir / "policies.png", title=title, stars=stars)
    print(
        json.dumps(
            {
                "task": args.task,
                "demos": args.demos,
                "train_demos": len(paths),
                "epochs": args.epochs,
                "size": args.size,
                "goal": args.goal,
                "results": out,
                "fisher_vs_state": fisher,
                "fisher_q1": q1,
                "plot": str(plot),
                "timings": timings,
            }
        )
    )


if __name__ == "__main__":
    main()
