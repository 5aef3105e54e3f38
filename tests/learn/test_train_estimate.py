"""The Train tab's estimate: window counts as the dataset makes them, time from throughput."""

from __future__ import annotations

import pytest

from dexforce_core.learn.dataset import DatasetCfg, EpisodeDataset
from dexforce_core.train_estimate import SAMPLES_PER_S, train_seconds, windows

from .episodes import make_episode


@pytest.mark.parametrize("lengths", [(120,), (90, 151, 300)])
def test_windows_count_as_the_dataset_does(lengths):
    episodes = [make_episode(n_frames=n) for n in lengths]
    assert windows(lengths) == len(EpisodeDataset(episodes, DatasetCfg()))


def test_time_is_steps_over_the_measured_rate():
    n = windows([150])  # one 5 s demo: 43 windows, one batch per epoch
    state = train_seconds([150], 100, "tiny", image=False)
    assert state == pytest.approx(100 * n / SAMPLES_PER_S[("tiny", "state")] + 0.05)
    assert train_seconds([150], 100, "paper", image=True) > 10 * state
    assert train_seconds([150] * 10, 100, "tiny", image=False) > 5 * state  # more data, longer
