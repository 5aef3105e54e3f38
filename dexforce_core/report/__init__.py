"""Reports: statistics (Fisher's exact test) and the paper-style plots."""

from dexforce_core.report.plots import force_error_curves, kf_ranges, outcome_bars
from dexforce_core.report.stats import ALPHA, Counts, compare_to_baseline, fisher_success

__all__ = [
    "ALPHA",
    "Counts",
    "compare_to_baseline",
    "fisher_success",
    "force_error_curves",
    "kf_ranges",
    "outcome_bars",
]
