"""`dexforce train | evaluate | report`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dexforce_core.commands.pipeline import add_pool_arguments, pool_options, run_with_bar
from dexforce_core.kinds import ACTIONS, MODEL_SIZES, OBSERVATIONS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train a Diffusion Policy on a task's Stage-2 recordings")
    p.add_argument("task")
    p.add_argument("--data-dir", type=Path, default=Path("recordings"))
    p.add_argument("--run", default=None, help="run name under <data-dir>/policies/")
    p.add_argument("--observation", default="state_ft", choices=OBSERVATIONS)
    p.add_argument("--action", default="force_informed", choices=ACTIONS)
    p.add_argument("--epochs", type=int, default=100)
    p.add_argument("--size", default="small", choices=MODEL_SIZES)
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--limit", type=int, default=None, help="use at most this many successful replays"
    )
    p.add_argument(
        "--resume", action="store_true", help="continue the run from its last checkpoint"
    )
    p.add_argument(
        "--threads", type=int, default=None, help="torch threads (1 is fastest on a busy CPU)"
    )
    p.add_argument(
        "--nproc", type=int, default=1,
        help="data-parallel ranks under torchrun: one per GPU (NCCL), or CPU processes (gloo)",
    )  # fmt: skip
    p.add_argument("--device", default="auto", help="auto, cpu, cuda or cuda:N (default: auto)")
    p.add_argument(
        "--precision", default="fp32", choices=("fp32", "bf16"), help="bf16: autocast (GPUs)"
    )
    p.add_argument(
        "--no-goal",
        dest="goal",
        action="store_false",
        help="hide the task's goal marker from state observations (the image variants see it)",
    )
    p.set_defaults(func=_train)

    p = sub.add_parser(
        "evaluate", help="closed-loop rollouts of a policy run; prints counts as JSON"
    )
    p.add_argument("checkpoint", type=Path, help="the run folder (policies/<run>)")
    p.add_argument("--data-dir", type=Path, default=Path("recordings"))
    p.add_argument("--n", type=int, default=30)
    p.add_argument("--variant", default="default")
    p.add_argument("--seed", type=int, default=10_000)
    p.add_argument("--device", default="auto", help="auto, cpu, cuda or cuda:N (default: auto)")
    p.add_argument(
        "--batch", type=int, default=None,
        help="rollouts stepped in lockstep, one batched inference each step (default on CUDA: 16)",
    )  # fmt: skip
    add_pool_arguments(p)
    p.set_defaults(func=_evaluate)

    p = sub.add_parser("report", help="compare evaluated policy runs: rates, Fisher's test, plot")
    p.add_argument("runs", type=Path, nargs="+", help="run folders with eval-<variant>.json")
    p.add_argument("--baseline", default=None, help="run name to test the others against")
    p.add_argument("--variant", default="default")
    p.add_argument("--out", type=Path, default=Path("report.png"))
    p.set_defaults(func=_report)


def _train(args: argparse.Namespace) -> int:
    from dexforce_core.learn.runs import train_policy
    from dexforce_core.recording import catalog

    paths = catalog.find(args.data_dir, args.task, stage="replay")
    run = args.run or f"{args.task}-{args.observation}-{args.action}"
    summary = run_with_bar(
        f"train {run}",
        train_policy,
        paths,
        args.data_dir / "policies" / run,
        observation=args.observation,
        action=args.action,
        epochs=args.epochs,
        seed=args.seed,
        resume=args.resume,
        size=args.size,
        batch_size=args.batch_size,
        threads=args.threads,
        goal=args.goal,
        limit=args.limit,
        nproc=args.nproc,
        device=args.device,
        precision=args.precision,
    )
    summary.pop("recordings", None)
    print(json.dumps(summary))
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from dexforce_core.learn.runs import evaluate

    result = run_with_bar(
        f"evaluate {args.checkpoint.name}",
        evaluate,
        args.checkpoint,
        args.data_dir,
        n=args.n,
        variant=args.variant,
        seed=args.seed,
        device=args.device,
        batch=args.batch,
        **pool_options(args),
    )
    print(json.dumps({k: v for k, v in result.items() if k != "recordings"}))
    return 0


def _report(args: argparse.Namespace) -> int:
    from dexforce_core.errors import NotFoundError
    from dexforce_core.report import Counts, compare_to_baseline, outcome_bars

    results = {}
    for run in args.runs:
        path = run / f"eval-{args.variant}.json"
        if not path.is_file():
            raise NotFoundError(f"{path} does not exist: run `dexforce evaluate {run}` first")
        results[run.name] = Counts.from_dict(json.loads(path.read_text()))
    tests = compare_to_baseline(results, args.baseline) if args.baseline else {}
    outcome_bars(
        results,
        args.out,
        title=f"variant: {args.variant}",
        stars={k: v["significant"] for k, v in tests.items()},
    )
    print(
        json.dumps(
            {
                "rates": {k: c.rate for k, c in results.items()},
                "fisher": tests,
                "plot": str(args.out),
            }
        )
    )
    return 0
