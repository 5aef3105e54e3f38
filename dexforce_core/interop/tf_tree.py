"""`TfTree`: the transforms of a bag's /tf and /tf_static, and lookups between frames.

Each edge is a child frame's pose in its parent frame: static (latest wins) or timed
(the last few samples by header stamp). `lookup(target, source, t_ns)` composes the
edges from both frames up to their common root, interpolating timed edges at `t_ns`
(positions linearly, orientations by normalised lerp) or taking the nearest sample
within `tol_ns`. Frame names are compared without a leading "/" (ROS 1 style ids).
Quaternions are w x y z.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from dexforce_core.transforms import mat_from_quat

Transform = tuple[np.ndarray, np.ndarray]
"""(R (3, 3), p (3,)): maps a point in the child frame to the parent frame, m."""


def frame_name(name: str) -> str:
    return name[1:] if name.startswith("/") else name


@dataclass
class _Edge:
    parent: str
    static: Transform | None = None
    samples: deque = field(default_factory=lambda: deque(maxlen=8))  # (t_ns, p, quat)


class TfTree:
    """Edges child -> parent; see the module docstring."""

    def __init__(self) -> None:
        self._edges: dict[str, _Edge] = {}

    def add(
        self,
        parent: str,
        child: str,
        pos: np.ndarray,
        quat_wxyz: np.ndarray,
        t_ns: int | None = None,
    ) -> None:
        """Add `child`'s pose in `parent`; `t_ns` None marks a static transform."""
        parent, child = frame_name(parent), frame_name(child)
        edge = self._edges.get(child)
        if edge is None or edge.parent != parent:
            edge = self._edges[child] = _Edge(parent)
        q = np.asarray(quat_wxyz, dtype=np.float64)
        q = q / max(float(np.linalg.norm(q)), 1e-12)
        if t_ns is None:
            edge.static = (mat_from_quat(q), np.asarray(pos, dtype=np.float64))
        elif not edge.samples or t_ns > edge.samples[-1][0]:
            edge.samples.append((t_ns, np.asarray(pos, dtype=np.float64), q))

    def static_copy(self) -> TfTree:
        """A tree with this one's static edges only."""
        out = TfTree()
        for child, edge in self._edges.items():
            if edge.static is not None:
                out._edges[child] = _Edge(edge.parent, edge.static)
        return out

    def __contains__(self, frame: str) -> bool:
        name = frame_name(frame)
        return name in self._edges or any(e.parent == name for e in self._edges.values())

    def newest_ns(self, frame: str) -> int | None:
        """Stamp of the newest timed sample of `frame`'s edge, or None."""
        edge = self._edges.get(frame_name(frame))
        return edge.samples[-1][0] if edge is not None and edge.samples else None

    def lookup(self, target: str, source: str, t_ns: int, tol_ns: int) -> Transform | None:
        """Pose of `source` in `target` at `t_ns`, or None when the frames are not
        connected or a timed edge has no sample around `t_ns` (within `tol_ns`)."""
        up_s = self._to_root(frame_name(source), t_ns, tol_ns)
        up_t = self._to_root(frame_name(target), t_ns, tol_ns)
        if up_s is None or up_t is None or up_s[0] != up_t[0]:
            return None
        (R_s, p_s), (R_t, p_t) = up_s[1], up_t[1]
        return R_t.T @ R_s, R_t.T @ (p_s - p_t)

    def _to_root(self, frame: str, t_ns: int, tol_ns: int) -> tuple[str, Transform] | None:
        R, p = np.eye(3), np.zeros(3)
        seen = {frame}
        while frame in self._edges:
            edge = self._edges[frame]
            step = edge.static if edge.static is not None else _at(edge.samples, t_ns, tol_ns)
            if step is None:
                return None
            R_e, p_e = step
            R, p = R_e @ R, R_e @ p + p_e
            frame = edge.parent
            if frame in seen:  # a cycle: not a tree
                return None
            seen.add(frame)
        return frame, (R, p)


def _at(samples: deque, t_ns: int, tol_ns: int) -> Transform | None:
    """A timed edge at `t_ns`: interpolated between the samples around it, else the
    nearest sample within `tol_ns`."""
    if not samples:
        return None
    times = [s[0] for s in samples]
    i = int(np.searchsorted(times, t_ns))
    if 0 < i < len(samples):
        (ta, pa, qa), (tb, pb, qb) = samples[i - 1], samples[i]
        if tb - ta <= 2 * tol_ns:
            w = (t_ns - ta) / (tb - ta)
            qb = qb if float(np.dot(qa, qb)) >= 0 else -qb
            q = qa + w * (qb - qa)
            return mat_from_quat(q / np.linalg.norm(q)), pa + w * (pb - pa)
    j = min(range(len(samples)), key=lambda k: abs(times[k] - t_ns))
    if abs(times[j] - t_ns) > tol_ns:
        return None
    _, p, q = samples[j]
    return mat_from_quat(q), p
