"""`dexforce recommend TASK`: a recommended k_f from the task's demos; prints JSON last."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from dexforce_core.commands.pipeline import add_pool_arguments, pool_options, run_with_bar
from dexforce_core.constants import RECOMMEND_K_F_STEP


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "recommend",
        help="sweep k_f on a task's demos: ranges' intersection, centre, force-error minimum",
    )
    p.add_argument("task")
    p.add_argument("--n", type=int, default=10, help="successful demos to sweep (first by id)")
    p.add_argument(
        "--step",
        type=float,
        default=RECOMMEND_K_F_STEP,
        help="k_f step, m/N (default %(default)s; the paper's 0.0001 takes 5x longer)",
    )
    p.add_argument("--variant", default="default", help="demos of this task variant")
    p.add_argument("--data-dir", type=Path, default=Path("recordings"))
    add_pool_arguments(p)
    p.add_argument("--plot", type=Path, help="also draw force error against k_f to this PNG")
    p.set_defaults(func=_recommend)


def _recommend(args: argparse.Namespace) -> int:
    from dexforce_core.pipeline import recommend

    result = run_with_bar(
        f"recommend {args.task}", recommend, args.task, args.data_dir,
        n=args.n, step=args.step, variant=args.variant, **pool_options(args),
    )  # fmt: skip
    print(summary(result), file=sys.stderr)
    if args.plot:
        from dexforce_core.report import force_error_curves

        force_error_curves({f"{args.task} ({args.variant})": result}, args.plot)
    print(json.dumps(result))
    return 0


def summary(r: dict) -> str:
    """A few lines for people: the range, centre, recommendation and fidelity."""
    from dexforce_core.fidelity import figures_text

    lines = [
        f"{r['task']} ({r['variant']}): {r['n_demos']} demos, step {r['step']:g} m/N"
        + (" (from the cache)" if r.get("cached") else "")
    ]
    if r["intersection"] is None:
        lines.append("  no permissible k_f: every demo's replay fails at 0.0045")
    else:
        lo, hi = r["intersection"]
        lines.append(f"  ranges' intersection [{lo:g}, {hi:g}] m/N, centre {r['centre']:g}")
        lines.append(f"  force-error minimum (recommended): {r['recommended']}")
    for name, key in (
        ("0.0045", "fidelity_at_default"),
        ("recommended", "fidelity_at_recommended"),
    ):
        fig = r.get(key)
        if fig:
            lines.append(f"  at {name}: {figures_text(fig)}")
    if r["excluded"]:
        lines.append(f"  fail at 0.0045 (no range): {', '.join(r['excluded'])}")
    return "\n".join(lines)
