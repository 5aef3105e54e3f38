"""Reports: statistics (Fisher's exact test) and the paper-style plots."""

from dexforce_core.report.plots import kf_ranges, outcome_bars
from dexforce_core.report.stats import ALPHA, Counts, compare_to_baseline, fisher_success

__all__ = ["ALPHA", "Counts", "compare_to_baseline", "fisher_success", "kf_ranges", "outcome_bars"]
