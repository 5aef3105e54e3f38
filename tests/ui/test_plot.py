"""The timeline chart's data: decimation keeps peaks, the cursor and bands are drawable."""

from __future__ import annotations

import numpy as np
import pytest
from ui_testlib import DEMO, TASK

from dexforce_core.recording import Annotation, RecordingReader
from studio_ui.plot import BAND_H, MAX_POINTS, ForceChart, bin_max, bins, with_cursor
from studio_ui.tracks import Playback, Track


def test_bin_max_keeps_a_one_sample_peak():
    t = np.arange(10_000) / 30.0
    y = np.zeros(10_000)
    y[4321] = 7.0
    starts = bins(t)
    assert len(starts) <= MAX_POINTS
    assert bin_max(y, starts).max() == 7.0


def test_cursor_is_a_vertical_stroke_at_t():
    x = np.array([0.0, 1.0, 2.0])
    cols = [np.array([5.0, 6.0, 7.0]), np.full(3, -1.0)]
    out = with_cursor(x, cols, cursor_col=1, t=1.5)
    np.testing.assert_allclose(out[0], [0, 1, 1.5, 1.5, 1.5, 2])
    np.testing.assert_allclose(out[1], [5, 6, 6, 6, 6, 7])  # held, no gap
    np.testing.assert_allclose(out[2], [-1, -1, -1, 1, -1, -1])


def test_chart_bands_follow_contact_and_events(demo_dir):
    reader = RecordingReader(demo_dir / TASK / f"{DEMO}.mcap")
    track = Track.open(reader, TASK, DEMO)
    track.events = [Annotation(1.0, 2.0, "slip")]
    chart = ForceChart(Playback(track))
    data = chart.data(t=2.5, k_f=0.0045)
    assert all(len(c) == len(data[0]) for c in data)
    assert np.all(np.diff(data[0]) >= 0)  # uPlot needs sorted x
    labels = [s["label"] for s in chart.series]
    for band in chart.bands:
        hi, lo = band["series"]
        assert labels[hi] == labels[lo]
        lift = data[hi] - data[lo]
        on = lift > 0
        if labels[hi] == "contact ff":
            assert on.any() and lift.max() == pytest.approx(BAND_H)
        if labels[hi] == "annotations":
            assert np.all((data[0][on] >= 1.0) & (data[0][on] <= 2.0)) and on.any()


def test_live_forces_below_the_noise_floor_read_zero_on_a_minimum_span():
    from studio_ui.plot import MIN_SPAN_N, live_chart

    t = np.arange(50) / 60.0
    fmag = np.full((50, 2), 1e-15)  # what the tared sensor reads once contact ends
    fmag[:10, 0] = 2.5
    contact = np.zeros((50, 2), dtype=bool)
    data, series, _, scales = live_chart(("ff", "th"), t[10:], fmag[10:], contact[10:], 10.0)
    assert np.all(data[1] == 0.0) and np.all(data[2] == 0.0)
    lo, hi = scales["N"]["range"]
    assert lo == 0.0 and hi >= MIN_SPAN_N
    data, _, _, scales = live_chart(("ff", "th"), t, fmag, contact, 10.0)
    assert data[1][0] == 2.5 and scales["N"]["range"][1] >= 2.5  # a real force fits
