"""Force fidelity: how well a Stage-2 replay reproduces its kinesthetic demo's forces.

Both recordings are put on one clock, the time since each one's first frame (a replay
starts at its demo's first frame; it may hold its last target longer, so only the
overlap is compared), and resampled onto the finer of their two frame grids by linear
interpolation of f. A replay that covers less than `MIN_COVERAGE` of the demo (it
stopped early, e.g. diverged) is refused, as are time axes that are not strictly
increasing or finger sets that differ.

Per finger, with D and R the frames where the demo's and the replay's |f| exceed the
contact threshold (0.55 N) and C = D u R the frames where either is in contact:

    rms_error_n = sqrt(mean_C |f_r - f_d|^2)                       (N)
    rel_error   = rms_error_n / sqrt(mean_C |f_d|^2)               (1)
    contact_iou = |D n R| / |D u R|                                (1)
    peak_ratio  = max_t |f_r| / max_t |f_d|                        (1)

`overall` pools the fingers: the means run over every (frame, finger) pair in contact,
the IoU sums the counts, the peak ratio compares the largest |f| of any finger. A figure
is None where it is undefined (no contact: no C; a demo that never pushes: no ratio).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from dexforce_core.errors import ConfigError, DexForceError
from dexforce_core.hand import in_contact

if TYPE_CHECKING:
    from dexforce_core.recording import RecordingMeta

MIN_COVERAGE = 0.9
"""The replay must span this fraction of the demo's duration to be compared."""
MAX_GRID = 1_000_000
"""Most samples of the common time grid (a finer grid means a time axis is broken)."""
_TINY_N = 1e-9


@dataclass(frozen=True)
class Forces:
    """One recording's forces on its own clock.

    Attributes:
        t: frame times, s, strictly increasing. Shape (T,).
        f: force each fingertip exerts on the environment, N, world. Shape (T, n, 3).
        fingers: the n finger names, in `f`'s order.
    """

    t: np.ndarray
    f: np.ndarray
    fingers: tuple[str, ...]

    @classmethod
    def of(cls, arrays: Mapping[str, np.ndarray], fingers: Sequence[str]) -> Forces:
        """From a recording's arrays ("t", "f": `RecordingReader.arrays()`, `Episode.arrays`)."""
        return cls(np.asarray(arrays["t"]), np.asarray(arrays["f"]), tuple(fingers))


@dataclass(frozen=True)
class Figures:
    """The fidelity figures of one finger or of all pooled (see the module docstring)."""

    rms_error_n: float | None
    rel_error: float | None
    contact_iou: float | None
    peak_ratio: float | None
    contact_frames: int


@dataclass(frozen=True)
class Fidelity:
    """Fidelity of a replay: per finger, pooled, and the common grid it was measured on."""

    fingers: dict[str, Figures]
    overall: Figures
    rate_hz: float
    n_frames: int
    duration_s: float

    def to_dict(self) -> dict:
        """JSON data (finite numbers or None) with "available": True."""
        return {
            "available": True,
            "rate_hz": round(self.rate_hz, 6),
            "n_frames": self.n_frames,
            "duration_s": round(self.duration_s, 6),
            "overall": _rounded(self.overall),
            "fingers": {name: _rounded(fig) for name, fig in self.fingers.items()},
        }


def unavailable(reason: str) -> dict:
    """The fidelity report of a replay that cannot be compared, with the reason."""
    return {"available": False, "reason": reason}


def force_fidelity(demo: Forces, replay: Forces) -> Fidelity:
    """Compare `replay`'s forces with `demo`'s; ConfigError when they cannot be aligned."""
    f_d, f_r, t_grid = align(demo, replay)
    both = np.stack([f_d, f_r])  # (2, N, n, 3)
    mag, on = np.linalg.norm(both, axis=-1), in_contact(both)
    err2 = np.sum((f_r - f_d) ** 2, axis=-1)
    per_finger = {
        name: _figures(mag[:, :, k], on[:, :, k], err2[:, k]) for k, name in enumerate(demo.fingers)
    }
    rate = (len(t_grid) - 1) / t_grid[-1]
    return Fidelity(
        per_finger, _figures(mag, on, err2), float(rate), len(t_grid), float(t_grid[-1])
    )


def fidelity_report(demo: Forces, replay: Forces) -> dict:
    """`force_fidelity(...).to_dict()`, or `unavailable(reason)` when it cannot be measured."""
    try:
        return force_fidelity(demo, replay).to_dict()
    except ConfigError as exc:
        return unavailable(str(exc))


def replay_fidelity(meta: RecordingMeta, pair: Callable[[], tuple[Forces, Forces]]) -> dict | None:
    """A recording's fidelity report: None unless it is a replay; the report stored in its
    metadata (extra "fidelity") when it has one; else measured on `pair()` -> (demo,
    replay) forces, and `unavailable(reason)` when `pair` raises a DexForceError (the
    demo cannot be found or read)."""
    if meta.stage != "replay":
        return None
    stored = meta.extra.get("fidelity")
    if isinstance(stored, dict) and "available" in stored:
        return stored
    if not meta.source_id:
        return unavailable("the replay names no source demo (metadata source_id)")
    try:
        demo, replay = pair()
    except DexForceError as exc:
        return unavailable(f"its demo {meta.task}/{meta.source_id} cannot be read: {exc}")
    return fidelity_report(demo, replay)


def force_error(report: Mapping | None) -> float | None:
    """The one number a sweep minimises: the pooled relative RMS force error of a report."""
    if not report or not report.get("available"):
        return None
    return report["overall"]["rel_error"]


def figures_text(fig: Mapping) -> str:
    """One line for people from a report's figures (a finger's, "overall", or medians)."""

    def num(key: str, fmt: str) -> str:
        value = fig.get(key)
        return "n/a" if value is None else format(value, fmt)

    return (
        f"RMS error {num('rms_error_n', '.2f')} N ({num('rel_error', '.0%')}), "
        f"contact IoU {num('contact_iou', '.2f')}, peak ratio {num('peak_ratio', '.2f')}"
    )


def align(demo: Forces, replay: Forces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(f_demo, f_replay) resampled onto a common grid (each (N, n, 3), the demo's finger
    order) and the grid (N,) s from 0; see the module docstring for what is refused."""
    t_d, f_d = _checked("demo", demo)
    t_r, f_r = _checked("replay", replay)
    if set(replay.fingers) != set(demo.fingers):
        raise ConfigError(
            f"the replay's fingers {replay.fingers} differ from the demo's {demo.fingers}"
        )
    f_r = f_r[:, [replay.fingers.index(name) for name in demo.fingers]]
    span_d, span = t_d[-1], min(t_d[-1], t_r[-1])
    if span < MIN_COVERAGE * span_d:
        raise ConfigError(
            f"the replay covers {t_r[-1]:.3f} s of the demo's {span_d:.3f} s; at least "
            f"{MIN_COVERAGE:.0%} is needed to compare them (a replay that stopped early)"
        )
    dt = min(float(np.median(np.diff(t_d))), float(np.median(np.diff(t_r))))
    n = int(np.floor(span / dt + 1e-6)) + 1
    if n > MAX_GRID:
        raise ConfigError(
            f"frame rates of {1 / dt:.0f} Hz over {span:.1f} s need {n} samples; "
            f"at most {MAX_GRID} can be aligned"
        )
    grid = np.arange(n) * dt
    return _resample(t_d, f_d, grid), _resample(t_r, f_r, grid), grid


def _checked(name: str, forces: Forces) -> tuple[np.ndarray, np.ndarray]:
    """Times from the first frame (T,) and forces (T, n, 3), validated."""
    t = np.asarray(forces.t, dtype=np.float64)
    f = np.asarray(forces.f, dtype=np.float64)
    if t.ndim != 1 or len(t) < 2:
        raise ConfigError(f"the {name} needs at least 2 frames on a (T,) time axis; got {t.shape}")
    if f.shape != (len(t), len(forces.fingers), 3):
        raise ConfigError(
            f"the {name}'s forces must have shape (T, n_fingers, 3) = "
            f"{(len(t), len(forces.fingers), 3)}; got {f.shape}"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(f))):
        raise ConfigError(f"the {name}'s times and forces must be finite; found NaN or Inf")
    if np.any(np.diff(t) <= 0):
        raise ConfigError(f"the {name}'s frame times must be strictly increasing")
    return t - t[0], f


def _resample(t: np.ndarray, f: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """f (T, n, 3) linearly interpolated at the times `grid` (N,) -> (N, n, 3)."""
    flat = f.reshape(len(t), -1)
    cols = [np.interp(grid, t, flat[:, j]) for j in range(flat.shape[1])]
    return np.stack(cols, axis=-1).reshape(len(grid), *f.shape[1:])


def _figures(mag: np.ndarray, on: np.ndarray, err2: np.ndarray) -> Figures:
    """Figures from |f| and contact of demo and replay (2, ...) and |f_r - f_d|^2 (...)."""
    (mag_d, mag_r), (on_d, on_r) = mag, on
    either = on_d | on_r
    n = int(either.sum())
    rms = float(np.sqrt(err2[either].mean())) if n else None
    demo_rms = float(np.sqrt((mag_d[either] ** 2).mean())) if n else 0.0
    peak_d = float(mag_d.max())
    return Figures(
        rms_error_n=rms,
        rel_error=rms / demo_rms if rms is not None and demo_rms > _TINY_N else None,
        contact_iou=float((on_d & on_r).sum() / n) if n else None,
        peak_ratio=float(mag_r.max()) / peak_d if peak_d > _TINY_N else None,
        contact_frames=n,
    )


def _rounded(fig: Figures) -> dict:
    return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in asdict(fig).items()}
