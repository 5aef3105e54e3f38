"""Rolling an object over one of its edges with one fingertip: a motion both the smiley
block (`reorient_smiley`) and the box on a step (`flip_box`) are taught with.

The fingertip presses on the object's top and is drawn towards the pivot edge; friction
at the fingertip turns the object about the edge, and the fingertip follows its top face
as it turns.
"""

from __future__ import annotations

import numpy as np

from dexforce_core.tasks.base import Waypoint


def roll_path(
    pivot: np.ndarray, back: np.ndarray, d: float, h: float, angles: np.ndarray, creep: float
) -> np.ndarray:
    """Fingertip centres (len(angles), 3) that follow the top face as an object rolls.

    The object rolls towards the horizontal unit vector `back` about its pivot edge by
    `angles` (rad). The tip centre starts h m above the pivot and d m from it (away from
    `back`). The fingertip rolls on the face, so the contact creeps away from the pivot
    by `creep` m per radian: r for a tip that keeps its orientation, more when the
    finger also pitches as it is drawn towards the palm."""
    along = d + creep * angles
    c, s = np.cos(angles), np.sin(angles)
    return pivot - np.outer(along * c - h * s, back) + np.outer(along * s + h * c, [0.0, 0.0, 1.0])


def roll_waypoints(
    tips0: np.ndarray,
    pivot: np.ndarray,
    back: np.ndarray,
    d: float,
    h: float,
    *,
    pull: float,
    creep: float,
    follow: float,
    t_roll: float,
    duration: float,
) -> list[Waypoint]:
    """A one-finger operator program that rolls an object about a pivot edge towards `back`.

    Approach above the contact (d, h) of `roll_path` and touch down (at 1.3 s); lead by
    `pull` m towards `back` so that friction starts the roll (0.25 s); follow the roll to
    `follow` rad in `t_roll` s keeping that lead; then, the object falling on its own,
    clear 2 cm along the rolled face's normal (0.2 s), lift 2 cm and hold to `duration`."""
    touch = roll_path(pivot, back, d, h, np.zeros(1), creep)[0]
    arc = roll_path(pivot, back, d - pull, h, np.linspace(0.0, follow, 6), creep)
    t0 = 1.55
    wps = [
        Waypoint(0.0, tips0[0]),
        Waypoint(0.8, touch + [0, 0, 0.015]),
        Waypoint(1.3, touch),
        Waypoint(t0, arc[0]),
    ]
    wps += [Waypoint(t0 + t_roll * k / (len(arc) - 1), p) for k, p in enumerate(arc) if k]
    normal = back * np.sin(follow) + np.array([0.0, 0.0, np.cos(follow)])
    clear = arc[-1] + normal * 0.02
    t1 = t0 + t_roll
    lift = clear + [0, 0, 0.02]
    return [*wps, Waypoint(t1 + 0.2, clear), Waypoint(t1 + 0.8, lift), Waypoint(duration, lift)]
