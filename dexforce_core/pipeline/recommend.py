"""A recommended k_f for a task, from its demos: ranges and force fidelity.

`recommend` sweeps k_f (pipeline.sweep) on up to `n` successful kinesthetic demos of a
task and variant (the first by id) and reports:

- the intersection of their permissible ranges and its centre, the k_f with the widest
  margin to every demo's range ends;
- `recommended`: the k_f of the sweep grid inside the intersection that minimises the
  median force error over the demos (`fidelity.force_error`: pooled relative RMS of
  |f_replay - f_demo|), so it is permissible on every demo;
- the median fidelity figures at 0.0045 (all demos) and at the recommendation, the
  per-demo ranges and minimisers, and the median error curve over k_f (for plots).

Demos whose replay fails at 0.0045 have no range; they are listed under "excluded"
and left out of the intersection. Results are cached per task (recommend_cache).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from dexforce_core.constants import K_F_DEFAULT, RECOMMEND_K_F_STEP
from dexforce_core.errors import ConfigError
from dexforce_core.fidelity import force_error
from dexforce_core.pipeline import recommend_cache as cache
from dexforce_core.pipeline.files import load_demo
from dexforce_core.pipeline.sweep import sweep_arrays
from dexforce_core.recording.catalog import find
from dexforce_core.recording.reader import read_meta
from dexforce_core.tasks import get_task
from dexforce_core.validate import check_int, choice, finite_float

MAX_DEMOS = 1000
FIGURES = ("rel_error", "rms_error_n", "contact_iou", "peak_ratio")
Progress = Callable[[float, str], None]


def pick_demos(data_dir: Path | str, task: str, variant: str, n: int) -> list[Path]:
    """The first `n` (by id) successful kinesthetic demos of `task` in `variant`."""
    paths = find(data_dir, task, stage="kinesthetic", label="success")
    return [p for p in paths if read_meta(p).extra.get("variant", "default") == variant][:n]


def recommend(
    task: str,
    data_dir: Path | str,
    *,
    n: int = 10,
    step: float = RECOMMEND_K_F_STEP,
    variant: str = "default",
    workers: int | None = None,
    backend: str | None = None,
    progress: Progress | None = None,
) -> dict:
    """Recommend k_f for `task` from its demos under `data_dir` (see the module docstring).
    Each demo's sweep runs on an episode pool (`workers`/`backend`, see dexforce_core.pool),
    whose choice does not change the result or its cache key.

    ConfigError for invalid arguments or when there is no successful demo to sweep. The
    result says "cached": True when it was served from the cache."""
    check_int("n", n, lo=1, hi=MAX_DEMOS)
    step = finite_float("sweep step (m/N)", step, lo=1e-5, hi=0.01)
    choice(f"variant of {task}", variant, get_task(task).info.variants)
    progress = progress or (lambda fraction, message: None)
    demos = [load_demo(p) for p in pick_demos(data_dir, task, variant, n)]
    if not demos:
        raise ConfigError(
            f"no successful kinesthetic demos of {task} ({variant}) under {data_dir}; "
            f"record some first, e.g. `dexforce collect {task} --n {n} --variant {variant}`"
        )
    key = cache.cache_key(demos, variant, step)
    hit = cache.lookup(data_dir, task, key)
    if hit is not None:
        progress(1.0, f"served from the cache ({len(demos)} demos)")
        return {**hit, "cached": True}
    t0 = time.perf_counter()
    sweeps: dict[str, dict] = {}
    for i, demo in enumerate(demos):
        # Each demo is an equal share of the bar, filled by its sweep's own (monotone)
        # fraction of replays done.
        head = f"demo {i + 1}/{len(demos)} {demo.id}"
        progress(i / len(demos), f"{head}: sweeping k_f")
        sweeps[demo.id] = sweep_arrays(
            task, demo.init, demo.x_o, demo.f, variant=variant, workers=workers, backend=backend,
            step=step, t=demo.arrays["t"], progress=_relay(progress, i, len(demos), head),
        )  # fmt: skip
    result = {"task": task, "variant": variant, "step": step, **summarise(sweeps)}
    result["seconds"] = round(time.perf_counter() - t0, 1)
    cache.store(data_dir, task, key, result)
    progress(1.0, _headline(result))
    return {**result, "cached": False}


def _relay(progress: Progress, i: int, n: int, head: str) -> Progress:
    """Demo `i` of `n`'s sweep progress as a share of the whole bar."""
    return lambda fraction, message: progress((i + fraction) / n, f"{head}: {message}")


def summarise(sweeps: Mapping[str, dict]) -> dict:
    """The recommendation from sweep results (`sweep_arrays`) keyed by demo id."""
    errors = {i: {_k(t[0]): force_error(t[3]) for t in s["trials"]} for i, s in sweeps.items()}
    reports = {i: {_k(t[0]): t[3] for t in s["trials"]} for i, s in sweeps.items()}
    ranged = [i for i, s in sweeps.items() if s["default_ok"]]
    out: dict = {
        "demos": list(sweeps),
        "n_demos": len(sweeps),
        "excluded": [i for i in sweeps if i not in ranged],
        "intersection": None,
        "centre": None,
        "recommended": None,
        "fidelity_at_default": _median_figures([reports[i].get(_k(K_F_DEFAULT)) for i in sweeps]),
        "fidelity_at_recommended": None,
        "per_demo": [_demo_row(i, s, errors[i]) for i, s in sweeps.items()],
        "curve": _curve(sweeps, errors),
    }
    if not ranged:
        return out
    lo = max(sweeps[i]["k_min"] for i in ranged)
    hi = min(sweeps[i]["k_max"] for i in ranged)
    out["intersection"] = [lo, hi]
    out["centre"] = _k((lo + hi) / 2)
    inside = sorted(k for k in errors[ranged[0]] if lo - 1e-9 <= k <= hi + 1e-9)
    medians = {k: _median([errors[i].get(k) for i in ranged]) for k in inside}
    scored = [(m, k) for k, m in medians.items() if m is not None]
    if scored:
        best = min(scored)[1]
        out["recommended"] = best
        out["fidelity_at_recommended"] = _median_figures([reports[i].get(best) for i in ranged])
    return out


def _demo_row(demo_id: str, sweep: dict, errors: dict[float, float | None]) -> dict:
    scored = [(e, k) for k, e in errors.items() if e is not None]
    return {
        "id": demo_id,
        "k_min": sweep["k_min"],
        "k_max": sweep["k_max"],
        "default_ok": sweep["default_ok"],
        "best_k_f": min(scored)[1] if scored else None,
        "error_at_default": errors.get(_k(K_F_DEFAULT)),
        "trials": len(sweep["trials"]),
    }


def _curve(sweeps: Mapping[str, dict], errors: Mapping[str, dict]) -> list[list]:
    """[[k_f, median error, 25th, 75th percentile, demos with an error, successes], ...]."""
    ks = sorted({k for e in errors.values() for k in e})
    rows = []
    for k in ks:
        vals = [e[k] for e in errors.values() if e.get(k) is not None]
        ok = sum(
            1 for s in sweeps.values() for t in s["trials"] if _k(t[0]) == k and t[1] == "success"
        )
        q = np.percentile(vals, [50, 25, 75]).round(6).tolist() if vals else [None] * 3
        rows.append([k, *q, len(vals), ok])
    return rows


def _median_figures(reports: list[dict | None]) -> dict | None:
    """Median over the available reports of each pooled figure, with their count."""
    pooled = [r["overall"] for r in reports if r and r.get("available")]
    if not pooled:
        return None
    return {"n": len(pooled), **{f: _median([p[f] for p in pooled]) for f in FIGURES}}


def _median(values: list[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return round(float(np.median(vals)), 6) if vals else None


def _k(k_f: float) -> float:
    return round(float(k_f), 6)


def _headline(result: dict) -> str:
    if result["intersection"] is None:
        return "no permissible k_f: every demo's replay fails at 0.0045"
    lo, hi = result["intersection"]
    best = result["recommended"]
    return f"range [{lo:g}, {hi:g}] m/N, centre {result['centre']:g}, recommended {best}"
