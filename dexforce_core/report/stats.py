"""Statistics for comparing policies: success rates and Fisher's exact test (paper, Q2)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from scipy.stats import fisher_exact

from dexforce_core.errors import ConfigError

ALPHA = 0.05


@dataclasses.dataclass(frozen=True)
class Counts:
    """Outcomes of n rollouts."""

    success: int
    partial: int
    failure: int

    def __post_init__(self) -> None:
        for name in ("success", "partial", "failure"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ConfigError(f"{name} count must be a non-negative integer, got {v!r}")

    @property
    def n(self) -> int:
        return self.success + self.partial + self.failure

    @property
    def rate(self) -> float:
        return self.success / self.n if self.n else 0.0

    @classmethod
    def from_dict(cls, d: Mapping[str, int]) -> Counts:
        return cls(int(d.get("success", 0)), int(d.get("partial", 0)), int(d.get("failure", 0)))


def fisher_success(a: Counts, b: Counts) -> dict:
    """Two-sided Fisher's exact test on success vs not, between two policies.

    Returns {"p_value", "odds_ratio", "significant" (p < 0.05), "rate_a", "rate_b"}.
    """
    if a.n == 0 or b.n == 0:
        raise ConfigError("both policies need at least one rollout to compare")
    table = [[a.success, a.n - a.success], [b.success, b.n - b.success]]
    odds, p = fisher_exact(table, alternative="two-sided")
    return {
        "p_value": float(p),
        "odds_ratio": float(odds),
        "significant": bool(p < ALPHA),
        "rate_a": a.rate,
        "rate_b": b.rate,
    }


def compare_to_baseline(results: Mapping[str, Counts], baseline: str) -> dict[str, dict]:
    """Fisher's test of every policy against `baseline` (e.g. the RGB-only policy)."""
    if baseline not in results:
        raise ConfigError(f"baseline {baseline!r} not among {', '.join(results)}")
    return {
        name: fisher_success(c, results[baseline])
        for name, c in results.items()
        if name != baseline
    }
