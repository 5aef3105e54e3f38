"""Per-frame observation and action features of one episode, for each paper variant.

An episode is a dict of numpy arrays sampled at 30 Hz, all with the same length T:

    "t" (T,) s; "x_o" (T, n, 3) observed fingertip positions, m, world;
    "f" (T, n, 3) contact force of each fingertip on the object, N, world;
    "moment" (T, n, 3) N m; "targets" (T, n, 3) force-informed targets x_f, m, world;
    optional "contact" (T, n) bool; "image" (T, H, W, 3) uint8; "object_pose" (T, 7)
    position (m) + quaternion wxyz; "goal" (T, 3) m, world, the task's goal marker.

State variants stand in for the wrist image, so they carry what the image shows that
the object pose does not: the goal marker's position, for tasks that draw one
(`Task.goal`). Without it slide_cube's goal, 3 cm from wherever the cube started, is
not observable once the cube moves (see the README's policy section).

Binary contact is the paper's definition, `|f| > threshold` (0.55 N), computed from
`f` so that it matches what the F/T sensor reads; the simulator's `contact` flag is
not used.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dexforce_core.episode_arrays import Episode, action_features, resample
from dexforce_core.errors import ConfigError
from dexforce_core.hand import in_contact
from dexforce_core.kinds import Action, Observation

__all__ = ["Episode", "action_features", "resample"]  # re-exported: defined in episode_arrays

# Which per-finger signals each observation variant concatenates, in order.
OBS_PARTS: dict[Observation, tuple[str, ...]] = {
    "rgb_ft": ("f", "moment"),
    "rgb_contact": ("contact",),
    "rgb": (),
    "state_ft": ("object_pose", "goal", "x_o", "f", "moment"),
    "state_contact": ("object_pose", "goal", "x_o", "contact"),
    "state": ("object_pose", "goal", "x_o"),
}
_FINGER_VECTORS = ("x_o", "f", "moment", "targets")


def episode_length(episode: Episode, needed: Sequence[str]) -> int:
    """Return T after checking that the `needed` arrays exist, agree on T and are well shaped."""
    missing = [k for k in needed if k not in episode]
    if missing:
        raise ConfigError(
            f"episode lacks {', '.join(missing)}; it has {', '.join(sorted(episode)) or 'nothing'}"
        )
    lengths = {k: np.shape(episode[k])[0] if np.ndim(episode[k]) else 0 for k in needed}
    if len(set(lengths.values())) != 1:
        raise ConfigError(f"episode arrays disagree on length T: {lengths}")
    for key in needed:
        _check_shape(key, np.asarray(episode[key]))
    return lengths[needed[0]]


def _check_shape(key: str, arr: np.ndarray) -> None:
    expected = {"t": 1, "object_pose": 2, "goal": 2, "contact": 2, "image": 4}.get(key, 3)
    ok = arr.ndim == expected
    if key in _FINGER_VECTORS:
        ok = ok and arr.shape[-1] == 3
    if key == "object_pose":
        ok = ok and arr.shape[-1] == 7
    if key == "goal":
        ok = ok and arr.shape[-1] == 3
    if key == "image":
        ok = ok and arr.shape[-1] == 3 and arr.dtype == np.uint8
    if not ok:
        want = {
            "t": "(T,)",
            "object_pose": "(T, 7)",
            "goal": "(T, 3)",
            "contact": "(T, n)",
            "image": "(T, H, W, 3) uint8",
        }.get(key, "(T, n, 3)")
        raise ConfigError(f"episode[{key!r}] must have shape {want}, got {arr.shape} {arr.dtype}")
    if arr.dtype != np.uint8 and arr.dtype != np.bool_ and not np.all(np.isfinite(arr)):
        raise ConfigError(f"episode[{key!r}] contains NaN or Inf")


def needed_keys(obs: Observation, action: Action) -> tuple[str, ...]:
    """Arrays an episode must hold for this observation and action variant ("goal" is
    optional: only tasks with a goal marker have it)."""
    keys = ["t", "x_o"]
    keys += [{"contact": "f"}.get(k, k) for k in OBS_PARTS[obs] if k != "goal"]
    keys += ["targets"] if action == "force_informed" else []
    keys += ["image"] if obs.startswith("rgb") else []
    return tuple(dict.fromkeys(keys))


def state_features(
    episode: Episode,
    obs: Observation,
    fingers: Sequence[int],
    contact_threshold_n: float,
    goal: bool = True,
) -> np.ndarray:
    """Low-dimensional observation per frame, shape `(T, Ds)` float32.

    Concatenates, in `OBS_PARTS[obs]` order: object pose (7), the goal marker (3, when
    `goal` and the episode has one), then per used finger `x_o` (3 each), `f` (3 each),
    `moment` (3 each) or binary contact (1 each). `rgb` has `Ds = 0` (the image is the
    only observation).
    """
    t_len = len(episode["t"])
    parts = [np.zeros((t_len, 0))]
    for key in OBS_PARTS[obs]:
        if key == "goal":
            if goal and "goal" in episode:
                _check_shape("goal", np.asarray(episode["goal"]))
                parts.append(np.asarray(episode["goal"]))
        elif key == "object_pose":
            parts.append(np.asarray(episode[key]))
        elif key == "contact":
            parts.append(in_contact(np.asarray(episode["f"])[:, fingers], contact_threshold_n))
        else:
            parts.append(np.asarray(episode[key])[:, fingers].reshape(t_len, -1))
    return np.concatenate(parts, axis=1).astype(np.float32)
