"""Job functions for the studio tests, run in real worker processes (imported by name)."""

from __future__ import annotations

import time

from pydantic import BaseModel

from server.job_kinds import JobKind, TrainParams


def train_then_fail(epochs: int, progress) -> dict:
    """Report a falling loss for `epochs` epochs, then fail the way a broken kind does."""
    for epoch in range(1, epochs + 1):
        time.sleep(0.15)
        progress(epoch / (epochs + 1), f"epoch {epoch}/{epochs} loss {1.0 / epoch:.4f}")
    raise RuntimeError("the learner ran out of data")


def _train(p: BaseModel, ctx) -> dict:
    return {"epochs": p.epochs}


FAILING_TRAIN = JobKind("train", TrainParams, "ui_fake_jobs:train_then_fail", _train)


def train_slowly(epochs: int, progress) -> dict:
    """Report loss `epochs / 1000 / epoch` for `epochs` epochs, 0.1 s each (a job whose
    losses say which job reported them)."""
    for epoch in range(1, epochs + 1):
        time.sleep(0.1)
        progress(epoch / epochs, f"epoch={epoch}/{epochs} loss={epochs / 1000 / epoch:.6f} eta_s=7")
    return {"epochs": epochs}


SLOW_TRAIN = JobKind("train", TrainParams, "ui_fake_jobs:train_slowly", _train)
