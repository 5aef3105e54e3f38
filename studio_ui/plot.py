"""The timeline's uPlot chart as data: per-finger |f|, k_f |f|, contact / event bands, cursor.

uPlot draws aligned series over one x array and cannot take gaps from a binary array
(NaN is drawn as a number), so:
- bands (contact per finger, annotations, trim) are uPlot `bands` filled between two
  helper series on the fixed 0-1 "band" scale: the upper edge lifts off the lower one
  where the band is on, so off-stretches have zero height;
- the cursor is three extra samples at the current time, on a "cursor" series that
  stays below the visible range except for a vertical stroke there.

Forces under NOISE_FLOOR_N are drawn as 0 (a tared sensor out of contact reads ~1e-15 N,
which an auto-scaled axis would blow up into noise with ticks "0 ... 0"), and the force
axis spans at least MIN_SPAN_N.

`ForceChart` is built once per loaded playback (decimated to at most MAX_POINTS by
max-per-bin, so force peaks survive) and yields the chart data for a cursor time and
k_f; `live_chart` does the same for the rolling live window.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import viser.uplot as up

from studio_ui.tracks import Playback, Track

MAX_POINTS = 600
FINGER_COLORS = {"ff": "#2f6fe4", "mf": "#16a34a", "rf": "#9333ea", "th": "#dc2626"}
BAND_H = 0.035
EVENT_COLOR = "rgba(245,135,25,0.55)"
TRIM_COLOR = "rgba(120,120,120,0.35)"
CURSOR_COLOR = "#f08c00"
NOISE_FLOOR_N = 1e-3
"""|f| below this is shown as 0 N."""
MIN_SPAN_N = 0.5
"""The force axis spans at least [0, MIN_SPAN_N] N."""


def finger_color(name: str, alpha: float = 1.0) -> str:
    hex_color = FINGER_COLORS.get(name, "#555555")
    r, g, b = (int(hex_color[i : i + 2], 16) for i in (1, 3, 5))
    return f"rgba({r},{g},{b},{alpha})"


def bins(t: np.ndarray, max_points: int = MAX_POINTS) -> np.ndarray:
    """Start indices of at most `max_points` equal bins over `t`."""
    if len(t) <= max_points:
        return np.arange(len(t))
    return np.unique(np.linspace(0, len(t), max_points, endpoint=False).astype(int))


def shown_force(fmag: np.ndarray) -> np.ndarray:
    """|f| (N) as drawn: values under NOISE_FLOOR_N become 0."""
    fmag = np.asarray(fmag, dtype=np.float64)
    return np.where(fmag < NOISE_FLOOR_N, 0.0, fmag)


def force_scale(fmag: np.ndarray) -> up.Scale:
    """The force axis: from 0 to the peak plus a margin, at least MIN_SPAN_N."""
    peak = float(np.max(fmag)) if np.size(fmag) else 0.0
    return {"auto": False, "range": (0.0, max(MIN_SPAN_N, 1.1 * peak))}


def bin_max(values: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Max of `values` (T, ...) over each bin beginning at `starts`."""
    return np.maximum.reduceat(values, starts, axis=0) if len(values) else values


class ForceChart:
    """Chart series for one playback; see the module docstring."""

    def __init__(self, playback: Playback) -> None:
        p = playback.primary
        self.fingers = p.fingers
        self.t_range = (playback.t_start, playback.t_end)
        self._idx = bins(p.t)
        self.x = p.t[self._idx]
        self._series: list[up.Series] = [{"label": "t (s)"}]
        self._columns: list[np.ndarray] = []
        self._bands: list[up.Band] = []
        self._kf_cols: list[int] = []
        self._s1_mag: np.ndarray | None = None
        self._add_forces(playback)
        contact = p.arrays["contact"][self._idx]
        for k, f in enumerate(self.fingers):
            level = 1.0 - (k + 1) * (BAND_H + 0.01)
            self._band(f"contact {f}", level, contact[:, k], finger_color(f, 0.55))
        self._band("annotations", 0.0, _inside(self.x, _spans(p, "annotation")), EVENT_COLOR)
        self._band("trim", BAND_H + 0.01, _inside(self.x, _spans(p, "trim")), TRIM_COLOR)
        self._cursor_col = len(self._columns)
        self._add(_line("now", CURSOR_COLOR, 2.0, "band"), np.full(len(self.x), -1.0))

    def _add_forces(self, playback: Playback) -> None:
        """|f| per finger (primary solid, companion dashed), k_f |f| of Stage 1 (dotted)."""
        p, other, s1 = playback.primary, playback.companion, playback.stage1
        fmag = shown_force(bin_max(np.linalg.norm(p.arrays["f"], axis=-1), self._idx))
        peaks = [fmag]
        for k, f in enumerate(self.fingers):
            self._add(_line(f"|f| {f} ({_stage(p)})", finger_color(f), 1.5, "N"), fmag[:, k])
        if other is not None and other.fingers == self.fingers:
            omag = shown_force(np.linalg.norm(other.arrays["f"], axis=-1)[_at(other, self.x)])
            peaks.append(omag)
            for k, f in enumerate(self.fingers):
                label, color = f"|f| {f} ({_stage(other)})", finger_color(f, 0.7)
                self._add(_line(label, color, 1.2, "N", dash=(5, 4)), omag[:, k])
        self._force_scale = force_scale(np.concatenate([m.ravel() for m in peaks]))
        if s1 is not None:
            self._s1_mag = shown_force(np.linalg.norm(s1.arrays["f"], axis=-1)[_at(s1, self.x)])
            for f in self.fingers:
                self._kf_cols.append(len(self._columns))
                line = _line(f"k_f|f| {f} (mm)", finger_color(f, 0.8), 1.0, "mm", dash=(1, 3))
                self._add(line, np.zeros(len(self.x)))

    # -- chart options -----------------------------------------------------------------

    @property
    def series(self) -> tuple[up.Series, ...]:
        return tuple(self._series)

    @property
    def bands(self) -> tuple[up.Band, ...]:
        return tuple(self._bands)

    @property
    def scales(self) -> dict[str, up.Scale]:
        return chart_scales(self.t_range, self._force_scale)

    @property
    def axes(self) -> tuple[up.Axis, ...]:
        return chart_axes(mm=bool(self._kf_cols))

    def data(self, t: float, k_f: float) -> tuple[np.ndarray, ...]:
        """The chart's columns with the cursor at `t` s and k_f |f| for `k_f` m/N."""
        cols = [c.copy() for c in self._columns]
        if self._s1_mag is not None:
            for k, col in enumerate(self._kf_cols):
                cols[col] = self._s1_mag[:, k] * k_f * 1000.0
        return with_cursor(self.x, cols, self._cursor_col, t)

    # -- building ----------------------------------------------------------------------

    def _add(self, series: up.Series, column: np.ndarray) -> int:
        self._series.append(series)
        self._columns.append(np.asarray(column, dtype=np.float64))
        return len(self._series) - 1

    def _band(self, label: str, level: float, on: np.ndarray, fill: str) -> None:
        edge = _line(label, "transparent", 0.0, "band")
        lo = self._add(edge, np.full(len(self.x), level))
        hi = self._add(edge.copy(), level + BAND_H * on.astype(np.float64))
        self._bands.append({"series": (hi, lo), "fill": fill})


def chart_scales(
    t_range: tuple[float, float], force: up.Scale | None = None
) -> dict[str, up.Scale]:
    """x over `t_range` s, the force axis `force` (default: [0, MIN_SPAN_N]), mm, bands."""
    return {
        "x": {
            "time": False,
            "range": (float(t_range[0]), float(max(t_range[1], t_range[0] + 1e-3))),
        },
        "N": force or force_scale(np.zeros(0)),
        "mm": {"auto": True},
        "band": {"auto": False, "range": (0.0, 1.0)},
    }


def chart_axes(mm: bool) -> tuple[up.Axis, ...]:
    axes: list[up.Axis] = [{}, {"scale": "N", "label": "|f| (N)"}]  # x: the slider says t (s)
    if mm:
        axes.append({"scale": "mm", "side": 1, "label": "k_f |f| (mm)", "grid": {"show": False}})
    return tuple(axes)


def with_cursor(
    x: np.ndarray, cols: Sequence[np.ndarray], cursor_col: int, t: float
) -> tuple[np.ndarray, ...]:
    """Insert three samples at `t` (values held from the sample before); the cursor column
    goes -1 -> 1 -> -1 there, a vertical stroke, and stays at -1 (hidden) elsewhere."""
    i = int(np.searchsorted(x, t, side="right"))
    src = max(i - 1, 0)
    xs = np.insert(x, i, [t, t, t])
    out = [xs]
    for k, col in enumerate(cols):
        fill = [-1.0, 1.0, -1.0] if k == cursor_col else [col[src]] * 3 if len(col) else [0.0] * 3
        out.append(np.insert(col, i, fill))
    return tuple(out)


def live_chart(
    fingers: Sequence[str], t: np.ndarray, fmag: np.ndarray, contact: np.ndarray, window_s: float
) -> tuple[tuple[np.ndarray, ...], tuple[up.Series, ...], tuple[up.Band, ...], dict]:
    """(data, series, bands, scales) of the rolling live plot: |f| per finger and contact
    bands over the last `window_s` s of `t` (N,), `fmag` and `contact` (N, n)."""
    series: list[up.Series] = [{"label": "t (s)"}]
    cols: list[np.ndarray] = []
    bands: list[up.Band] = []
    fmag = shown_force(fmag)
    for k, f in enumerate(fingers):
        series.append(_line(f"|f| {f}", finger_color(f), 1.5, "N"))
        cols.append(fmag[:, k])
    for k, f in enumerate(fingers):
        level = 1.0 - (k + 1) * (BAND_H + 0.01)
        for edge in (np.full(len(t), level), level + BAND_H * contact[:, k].astype(float)):
            series.append(_line(f"contact {f}", "transparent", 0.0, "band"))
            cols.append(edge)
        bands.append({"series": (len(series) - 1, len(series) - 2), "fill": finger_color(f, 0.55)})
    end = float(t[-1]) if len(t) else 0.0
    in_window = fmag[t >= end - window_s] if len(t) else fmag
    scales = chart_scales((max(0.0, end - window_s), max(end, window_s)), force_scale(in_window))
    return (t, *cols), tuple(series), tuple(bands), scales


def _line(
    label: str, stroke: str, width: float, scale: str, dash: tuple[float, ...] | None = None
) -> up.Series:
    series: up.Series = {"label": label, "stroke": stroke, "width": width, "scale": scale}
    if dash is not None:
        series["dash"] = dash
    return series


def _stage(track: Track) -> str:
    return {"kinesthetic": "Stage 1", "replay": "Stage 2"}.get(track.stage, track.stage)


def _at(track: Track, x: np.ndarray) -> np.ndarray:
    """Indices of `track`'s frames at or before each time in `x`."""
    i = np.searchsorted(track.t, x, side="right") - 1
    return np.clip(i, 0, len(track.t) - 1)


def _spans(track: Track, kind: str) -> list[tuple[float, float]]:
    return [(e.t0, e.t1) for e in track.events if e.kind == kind]


def _inside(x: np.ndarray, spans: list[tuple[float, float]]) -> np.ndarray:
    on = np.zeros(len(x), dtype=bool)
    for t0, t1 in spans:
        on |= (x >= t0) & (x <= t1)
    return on
