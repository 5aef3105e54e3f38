"""`TfCheck`: the /tf cross-check of an import, fingertip frames vs forward kinematics.

Twice a second (every `CHECK_EVERY` frames) the import queues where forward kinematics
puts each finger's /tf frame (`tf_frame`, at `tf_point` on the distal link) in the palm
frame; once /tf has been read past that time, the same frame is looked up in the tree
and the distance kept. Only the /tf messages near a check time are decoded (`wants`).
Millimetres are the difference between the driver's URDF and the studio's model;
centimetres, a wrong finger mapping (`warnings`).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np

from dexforce_core.constants import FRAME_HZ
from dexforce_core.interop.ros2_bag import stamp_ns
from dexforce_core.interop.ros2_plan import Plan, is_static
from dexforce_core.interop.tf_tree import TfTree

CHECK_EVERY = 15
"""Frames between /tf cross-checks (2 Hz)."""
TF_TOL_NS = 20_000_000
"""How far from a check time a /tf message may be and still be used."""
TF_WARN_MM = 5.0
WAIT_NS = 500_000_000
"""How long a check waits for /tf past its time before it counts as missing."""


class TfCheck:
    """The /tf cross-check: fingertip frames in the palm frame vs forward kinematics."""

    def __init__(self, plan: Plan, tf: TfTree, R_palm: np.ndarray, p_palm: np.ndarray) -> None:
        self.tf, self.palm = tf, plan.rmap.palm_frame
        self.R_palm, self.p_palm = R_palm, p_palm
        self.fingers = {
            f.name: (i, f.tf_frame, f.tf_point)
            for i, f in enumerate(plan.fingers)
            if f.tf_frame is not None
        }
        self.dynamic = bool(self.fingers) and any(not is_static(t) for t in plan.tf_topics)
        self.queued: deque[tuple[int, dict[str, np.ndarray]]] = deque()
        self.errors: dict[str, list[float]] = {name: [] for name in self.fingers}
        self.missing: dict[str, int] = dict.fromkeys(self.fingers, 0)
        self.newest = 0

    def wants(self, raw: bytes, t0: int) -> bool:
        """Whether a /tf message is near a check time (only those are decoded)."""
        if not self.dynamic or len(raw) < 16 or raw[4:8] == b"\0\0\0\0":
            return False
        t = stamp_ns(raw, 4)
        period = CHECK_EVERY * 1e9 / FRAME_HZ
        nearest = t0 + round(round((t - t0) / period) * period)
        return abs(t - nearest) <= TF_TOL_NS

    def saw(self, raw: bytes) -> None:
        """Note a decoded /tf message (checks wait until /tf has passed their time)."""
        if len(raw) >= 16 and raw[4:8] != b"\0\0\0\0":
            self.newest = max(self.newest, stamp_ns(raw, 4))

    def queue(self, T: int, R_d: np.ndarray, p_d: np.ndarray) -> None:
        """A check at bag time T, from the distal links' world poses (n, 3, 3), (n, 3)."""
        if not self.fingers:
            return
        points = {
            name: self.R_palm.T @ (p_d[i] + R_d[i] @ point - self.p_palm)
            for name, (i, _, point) in self.fingers.items()
        }
        self.queued.append((T, points))

    def evaluate(self, clock: int, final: bool) -> None:
        """Run the queued checks /tf can answer (all of them when `final`)."""
        while self.queued:
            T, points = self.queued[0]
            if not final and self.dynamic and self.newest < T and clock < T + WAIT_NS:
                return
            self.queued.popleft()
            for name, p_fk in points.items():
                found = self.tf.lookup(self.palm, self.fingers[name][1], T, TF_TOL_NS)
                if found is None:
                    self.missing[name] += 1
                else:
                    self.errors[name].append(float(np.linalg.norm(found[1] - p_fk)))

    def summary(self) -> dict[str, Any]:
        """Per finger: max and RMS disagreement (mm) over n checks, or why there is none."""
        out: dict[str, Any] = {}
        for name, errs in self.errors.items():
            if errs:
                e = np.array(errs) * 1000
                out[name] = {
                    "max_mm": round(float(e.max()), 4),
                    "rms_mm": round(float(math.sqrt(np.mean(e**2))), 4),
                    "n": len(errs),
                }
            else:
                out[name] = {"n": 0, "missing": self.missing[name]}
        return out

    def warnings(self) -> list[str]:
        """One line per finger whose disagreement points at a wrong mapping."""
        out = []
        for name, s in self.summary().items():
            if s.get("max_mm", 0.0) > TF_WARN_MM:
                out.append(
                    f"{name}: the fingertip in /tf is up to {s['max_mm']:.1f} mm from forward "
                    "kinematics: check the map's joints for that finger (a wrong mapping "
                    "shows up as centimetres)"
                )
        return out
