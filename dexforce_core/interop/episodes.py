"""Recordings -> export episodes: the checked selection, and each episode's arrays.

Both dataset formats take the same episodes. `plan` checks a selection before anything
is written: every recording passes its integrity check (CRCs of every byte, then the
recording contract) or is skipped with a warning (refused with `strict`), they are of
one task and one hand layout, have what the action needs and, when images are asked
for, wrist images of one size. `load` reads one episode at the export rate.

An episode at `fps` keeps every `rate_hz / fps`-th frame (30 Hz -> 10 Hz keeps frames
0, 3, 6, ...); its timestamps are `frame_index / fps`. Features, float32, per frame:
- state (Ds,): per used finger x_o (3, m, world), then per finger f (3, N, the force on
  the object), then per finger moment (3, N m), then the 16 joint angles q (rad);
- action (Da,): per used finger the force-informed target x_f (3, m) recorded with the
  replay, or with action "observed" the next frame's x_o (the last frame repeats);
  the same definition the project's own training uses (`episode_arrays`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dexforce_core.episode_arrays import action_features, resample
from dexforce_core.errors import ConfigError, RecordingError
from dexforce_core.kinds import ACTIONS, Action
from dexforce_core.recording import RecordingReader
from dexforce_core.recording.guard import read_guard
from dexforce_core.recording.integrity import check_integrity
from dexforce_core.recording.paths import recording_id_from_path
from dexforce_core.validate import check_int, choice

log = logging.getLogger(__name__)

_STATE_PARTS = ("x_o", "f", "moment")
_MAX_NAMED = 8  # recordings named in one error message


@dataclass(frozen=True)
class ExportCfg:
    """What an export keeps: frame rate (Hz, dividing the recordings' rate), the action,
    and whether wrist images go out (video / image arrays)."""

    fps: int = 30
    action: Action = "force_informed"
    images: bool = True

    def __post_init__(self) -> None:
        check_int("fps", self.fps, lo=1, hi=1000)
        choice("action", self.action, ACTIONS)


@dataclass(frozen=True)
class Source:
    """A recording that passed `plan`: its path, id and length at the export rate."""

    path: Path
    id: str
    length: int
    stride: int


@dataclass(frozen=True)
class Plan:
    """A checked selection (see the module docstring)."""

    sources: tuple[Source, ...]
    skipped: tuple[tuple[Path, str], ...]
    task: str
    fingers: tuple[str, ...]
    joint_names: tuple[str, ...]
    image_shape: tuple[int, int, int] | None
    state_names: tuple[str, ...] = field(default=())
    action_names: tuple[str, ...] = field(default=())

    @property
    def total_frames(self) -> int:
        return sum(s.length for s in self.sources)


@dataclass(frozen=True)
class Episode:
    """One recording at the export rate. Shapes: T frames, n used fingers."""

    source: Source
    timestamp: np.ndarray  # (T,) float32 s, frame_index / fps
    state: np.ndarray  # (T, Ds) float32, see the module docstring
    action: np.ndarray  # (T, Da) float32
    x_o: np.ndarray  # (T, n, 3) float32 m, world
    f: np.ndarray  # (T, n, 3) float32 N
    images: np.ndarray | None  # (T, H, W, 3) uint8


def plan(paths: list[Path], cfg: ExportCfg, *, strict: bool = False) -> Plan:
    """Check a selection of recordings for export (see the module docstring).

    Raises:
        ConfigError: nothing selected, nothing left after skipping, mixed tasks or hand
            layouts, no targets for action "force_informed", no images while images are
            asked for, a rate `fps` does not divide. Each message names the recordings.
        RecordingError: with `strict`, recordings that fail their integrity check.
    """
    if not paths:
        raise ConfigError("no recordings selected: nothing to export")
    checked, skipped = [], []
    for path in map(Path, paths):
        try:
            checked.append(_inspect(path, cfg))
        except RecordingError as exc:
            skipped.append((path, str(exc)))
    if skipped:
        listing = "; ".join(f"{p.name}: {why}" for p, why in skipped)
        if strict:
            raise RecordingError(
                f"{len(skipped)} recording(s) fail their integrity check, export refused "
                f"(strict): {listing}"
            )
        log.warning(
            "skipping %d recording(s) that fail their integrity check: %s", len(skipped), listing
        )
    if not checked:
        raise ConfigError("no readable recordings left to export (all failed their check)")
    return _consistent(checked, skipped, cfg)


@dataclass(frozen=True)
class _Inspected:
    source: Source
    task: str
    fingers: tuple[str, ...]
    joint_names: tuple[str, ...]
    has_targets: bool
    image_shape: tuple[int, int, int] | None


def _inspect(path: Path, cfg: ExportCfg) -> _Inspected:
    """Integrity check and what the consistency checks need (RecordingError if unreadable)."""
    with read_guard(path, "check recording"):
        check_integrity(path.read_bytes())
    with RecordingReader(path) as rec:
        arrays, meta = rec.arrays(), rec.meta
        stride = _stride(path, meta.rate_hz, cfg.fps)
        t = arrays["t"][::stride]
        shape = None
        if cfg.images and _has_image_per_frame(arrays.get("image_t"), t, meta.rate_hz):
            image = rec.image_at(float(t[0]))
            shape = None if image is None else (image.shape[0], image.shape[1], image.shape[2])
        source = Source(path, recording_id_from_path(path), len(t), stride)
        has_targets = "targets" in arrays
        return _Inspected(source, meta.task, meta.fingers, rec.joint_names, has_targets, shape)


def _has_image_per_frame(image_t: np.ndarray | None, t: np.ndarray, rate_hz: float) -> bool:
    """Whether every frame time in `t` has an image within half a frame period."""
    if image_t is None or len(image_t) == 0:
        return False
    after = np.clip(np.searchsorted(image_t, t), 0, len(image_t) - 1)
    before = np.clip(after - 1, 0, len(image_t) - 1)
    gaps = np.minimum(np.abs(image_t[after] - t), np.abs(image_t[before] - t))
    return bool(gaps.max() <= 0.5 / rate_hz)


def _stride(path: Path, rate_hz: float, fps: int) -> int:
    stride = round(rate_hz / fps)
    if stride < 1 or abs(stride * fps - rate_hz) > 1e-6:
        raise ConfigError(
            f"fps={fps} does not divide the {rate_hz:g} Hz of {path.name}; allowed: the "
            f"divisors of {rate_hz:g} (e.g. 30 or 10)"
        )
    return stride


def _names(items: list[_Inspected]) -> str:
    names = [i.source.id for i in items]
    more = f" and {len(names) - _MAX_NAMED} more" if len(names) > _MAX_NAMED else ""
    return ", ".join(names[:_MAX_NAMED]) + more


def _consistent(items: list[_Inspected], skipped: list, cfg: ExportCfg) -> Plan:
    for what, key in (("tasks", "task"), ("finger sets", "fingers"), ("joints", "joint_names")):
        groups: dict[object, list[_Inspected]] = {}
        for item in items:
            groups.setdefault(getattr(item, key), []).append(item)
        if len(groups) > 1:
            detail = "; ".join(f"{k}: {_names(v)}" for k, v in groups.items())
            raise ConfigError(f"recordings of mixed {what} cannot form one dataset: {detail}")
    if cfg.action == "force_informed":
        lacking = [i for i in items if not i.has_targets]
        if lacking:
            raise ConfigError(
                f"recordings without force-informed targets (/hand/targets): {_names(lacking)}; "
                "export Stage-2 replays, or use action 'observed'"
            )
    shape = None
    if cfg.images:
        lacking = [i for i in items if i.image_shape is None]
        if lacking:
            raise ConfigError(
                f"recordings without a wrist image at every exported frame: {_names(lacking)}; "
                "replay them with images, or export without video (--no-video)"
            )
        shapes = {i.image_shape for i in items if i.image_shape is not None}
        if len(shapes) > 1:
            raise ConfigError(f"wrist images of different sizes {sorted(shapes)}: {_names(items)}")
        shape = shapes.pop()
    first = items[0]
    return Plan(
        sources=tuple(i.source for i in items),
        skipped=tuple(skipped),
        task=first.task,
        fingers=first.fingers,
        joint_names=first.joint_names,
        image_shape=shape,
        state_names=state_names(first.fingers, first.joint_names),
        action_names=action_names(first.fingers, cfg.action),
    )


def state_names(fingers: tuple[str, ...], joint_names: tuple[str, ...]) -> tuple[str, ...]:
    """Per-element names of the state, e.g. "ff.x_o.x", "th.moment.z", "ffj0"."""
    parts = [f"{f}.{p}.{a}" for p in _STATE_PARTS for f in fingers for a in "xyz"]
    return (*parts, *joint_names)


def action_names(fingers: tuple[str, ...], action: Action) -> tuple[str, ...]:
    """Per-element names of the action: "ff.x_f.x" ..., or "ff.x_o_next.x" for observed."""
    what = "x_f" if action == "force_informed" else "x_o_next"
    return tuple(f"{f}.{what}.{a}" for f in fingers for a in "xyz")


def load(source: Source, cfg: ExportCfg) -> Episode:
    """One recording's episode at the export rate (RecordingError if it cannot be read)."""
    with RecordingReader(source.path) as rec:
        raw = resample(rec.arrays(), source.stride)
        images = rec.images_at(raw["t"])[0] if cfg.images else None
    n_frames = len(raw["t"])
    fingers = list(range(raw["x_o"].shape[1]))
    state = np.concatenate(
        [raw[k].reshape(n_frames, -1) for k in _STATE_PARTS] + [raw["q"]], axis=1
    ).astype(np.float32)
    return Episode(
        source=source,
        timestamp=(np.arange(n_frames) / cfg.fps).astype(np.float32),
        state=state,
        action=action_features(raw, cfg.action, fingers),
        x_o=raw["x_o"].astype(np.float32),
        f=raw["f"].astype(np.float32),
        images=images,
    )
