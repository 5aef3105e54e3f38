"""`Frame`, one 30 Hz sample of a recording, and `FrameLayout`, what every frame carries.

Inside the library a frame travels as a *row*: a dict of float64/bool arrays keyed like
`RecordingReader.arrays()` without the time axis ("t" (), "x_o" (n, 3), "contact" (n,),
"q" (J,), "objects/<name>/pos" (3,), "links/<name>/quat" (4,), ...). Quaternions are
w x y z everywhere in the project.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from dexforce_core.errors import ConfigError

Pose = tuple[np.ndarray, np.ndarray]
"""(position (3,) m, quaternion w x y z (4,)), world frame."""

_FINGER_KEYS = ("x_o", "f", "moment")
_JOINT_KEYS = ("q", "qd", "tau")
_OPTIONAL_FINGER_KEYS = ("targets", "operator")


@dataclass
class Frame:
    """One sample; arrays are in `meta.fingers` order (n fingers) and joint-name order (J).

    Attributes:
        t: sim time, s.
        x_o: (n, 3) m, observed fingertip positions, world.
        f: (n, 3) N, force each fingertip exerts on the environment, world.
        moment: (n, 3) N m, fingertip moments, world.
        contact: (n,) bool, fingertip in contact.
        q, qd, tau: (J,) joint positions (rad), velocities (rad/s), torques (N m).
        targets: (n, 3) m, commanded fingertip targets (replay/rollout), or None.
        operator: (n, 3) m, simulated operator hand points (kinesthetic), or None.
        objects: name -> (pos (3,) m, quat wxyz (4,)), world.
        links: hand link name -> (pos (3,) m, quat wxyz (4,)), world; drawn via /tf.
        image: (H, W, 3) uint8 wrist image, or None.
    """

    t: float
    x_o: np.ndarray
    f: np.ndarray
    moment: np.ndarray
    contact: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    targets: np.ndarray | None = None
    operator: np.ndarray | None = None
    objects: dict[str, Pose] = field(default_factory=dict)
    links: dict[str, Pose] = field(default_factory=dict)
    image: np.ndarray | None = None


@dataclass(frozen=True)
class FrameLayout:
    """What every frame of one recording carries; the first frame written fixes it."""

    fingers: tuple[str, ...]
    joint_names: tuple[str, ...]
    has_targets: bool = False
    has_operator: bool = False
    objects: tuple[str, ...] = ()
    links: tuple[str, ...] = ()

    @classmethod
    def of_frame(
        cls, frame: Frame, fingers: tuple[str, ...], joint_names: tuple[str, ...]
    ) -> FrameLayout:
        """The layout `frame` has; names must be non-empty strings."""
        for kind, names in (("object", frame.objects), ("link", frame.links)):
            for name in names:
                if not isinstance(name, str) or not name:
                    raise ConfigError(f"{kind} names must be non-empty strings, got {name!r}")
        return cls(
            fingers=fingers,
            joint_names=joint_names,
            has_targets=frame.targets is not None,
            has_operator=frame.operator is not None,
            objects=tuple(frame.objects),
            links=tuple(frame.links),
        )

    @classmethod
    def of_arrays(
        cls, arrays: Mapping[str, np.ndarray], fingers: Sequence[str], joint_names: Sequence[str]
    ) -> FrameLayout:
        """The layout of arrays keyed like `RecordingReader.arrays()`."""
        return cls(
            fingers=tuple(fingers),
            joint_names=tuple(joint_names),
            has_targets="targets" in arrays,
            has_operator="operator" in arrays,
            objects=_names(arrays, "objects/"),
            links=_names(arrays, "links/"),
        )

    def row(self, frame: Frame) -> dict[str, np.ndarray]:
        """Check `frame` against this layout and return it as a row of float64/bool arrays.

        Poses are stacked in layout order: "links/pos" (L, 3), "links/quat" (L, 4),
        "objects/pos" (K, 3), "objects/quat" (K, 4) (see `split_poses`).

        Raises:
            ConfigError: wrong shape, NaN/Inf, or a frame whose optional parts differ from
                the first frame's (targets, operator, object or link names).
        """
        self._check_parts(frame)
        n, j = len(self.fingers), len(self.joint_names)
        row: dict[str, np.ndarray] = {"t": _as_float("t", frame.t, ())}
        for key in _FINGER_KEYS:
            row[key] = _as_float(key, getattr(frame, key), (n, 3))
        row["contact"] = _as_bool("contact", frame.contact, (n,))
        for key in _JOINT_KEYS:
            row[key] = _as_float(key, getattr(frame, key), (j,))
        for key in _OPTIONAL_FINGER_KEYS:
            value = getattr(frame, key)
            if value is not None:
                row[key] = _as_float(key, value, (n, 3))
        for prefix, poses in (("objects", frame.objects), ("links", frame.links)):
            if poses:
                row[f"{prefix}/pos"], row[f"{prefix}/quat"] = _poses(prefix, poses)
        if not np.isfinite(
            np.concatenate([v.ravel() for k, v in row.items() if k != "contact"])
        ).all():
            bad = [k for k, v in row.items() if k != "contact" and not np.isfinite(v).all()]
            raise ConfigError(f"frame at t={frame.t} has NaN/Inf in {', '.join(bad)}")
        return row

    def split_poses(self, stacked: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Rows stacked over time (T, ...) with stacked poses -> per-name keys
        "links/<name>/pos" (T, 3), "links/<name>/quat" (T, 4), likewise for objects."""
        out = {k: v for k, v in stacked.items() if not k.startswith(("links/", "objects/"))}
        for prefix, names in (("objects", self.objects), ("links", self.links)):
            for k, name in enumerate(names):
                out[f"{prefix}/{name}/pos"] = stacked[f"{prefix}/pos"][:, k].copy()
                out[f"{prefix}/{name}/quat"] = stacked[f"{prefix}/quat"][:, k].copy()
        return out

    def _check_parts(self, frame: Frame) -> None:
        for key, has in (("targets", self.has_targets), ("operator", self.has_operator)):
            if (getattr(frame, key) is not None) != has:
                state = "carry" if has else "not carry"
                raise ConfigError(f"every frame must {state} {key}, like the first frame")
        for kind, want, got in (
            ("objects", self.objects, frame.objects),
            ("links", self.links, frame.links),
        ):
            if tuple(got) != want:
                raise ConfigError(
                    f"frame {kind} {sorted(got)} differ from the first frame's; "
                    f"allowed: {', '.join(want) or 'none'} (same names, same order)"
                )

    def frame(self, arrays: Mapping[str, np.ndarray], i: int) -> Frame:
        """Frame `i` of `arrays` (keyed like `RecordingReader.arrays()`), as copies."""

        def poses(prefix: str, names: tuple[str, ...]) -> dict[str, Pose]:
            return {
                n: (arrays[f"{prefix}/{n}/pos"][i].copy(), arrays[f"{prefix}/{n}/quat"][i].copy())
                for n in names
            }

        opt = {k: arrays[k][i].copy() for k in _OPTIONAL_FINGER_KEYS if k in arrays}
        return Frame(
            t=float(arrays["t"][i]),
            **{k: arrays[k][i].copy() for k in (*_FINGER_KEYS, "contact", *_JOINT_KEYS)},
            targets=opt.get("targets"),
            operator=opt.get("operator"),
            objects=poses("objects", self.objects),
            links=poses("links", self.links),
        )


def _names(arrays: Mapping[str, np.ndarray], prefix: str) -> tuple[str, ...]:
    return tuple(
        k[len(prefix) : -len("/pos")] for k in arrays if k.startswith(prefix) and k.endswith("/pos")
    )


def _as_float(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be numbers of shape {shape}, got {value!r}") from None
    if arr.shape != shape:
        raise ConfigError(f"{name} must have shape {shape}, got {arr.shape}")
    return arr


def _as_bool(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value)
    if arr.shape != shape or arr.dtype.kind not in "biu":
        raise ConfigError(f"{name} must be booleans of shape {shape}, got {arr.dtype} {arr.shape}")
    return arr.astype(bool)


def _poses(prefix: str, poses: dict[str, Pose]) -> tuple[np.ndarray, np.ndarray]:
    """Stack name -> (pos, quat) into (L, 3) and (L, 4) arrays."""
    for name, pose in poses.items():
        if not isinstance(pose, tuple | list) or len(pose) != 2:
            raise ConfigError(
                f"{prefix}[{name!r}] must be (pos (3,), quat wxyz (4,)), got {pose!r}"
            )
    count = len(poses)
    pos = _as_float(f"{prefix} positions", [p[0] for p in poses.values()], (count, 3))
    return pos, _as_float(f"{prefix} quaternions", [p[1] for p in poses.values()], (count, 4))
