"""unscrew_nut: twist a hex nut off a threaded post with thumb and index, then lift it.

The nut (M20-like: 30 mm across flats, 14 mm thick, 60 g) turns on a vertical post with
a right-hand thread of pitch 2.5 mm: turning it counter-clockwise (seen from above)
raises it. The thread is the unrolled helix: a hidden pin, tied by tendon equalities to
(pitch radius * turn, lift) of the nut, runs in a straight channel inclined by the
thread's lead, so turn and lift are coupled by the pitch while the pin is in the
channel and free once it has left it: the nut is then off the thread, on the post's
plain shank, and slides up it freely. The thread's friction (steel, 0.3) scales with the
axial load. The nut starts screwed on by 0-360 deg (variant `ood`: 360-900 deg) past
the point where it comes off.

The operator pinches two opposite flats and twists them from -30 to +30 deg, lets go,
swings back round the corners and re-grasps, until the nut is 20 deg past the thread's
end, at the same pace however many strokes that takes (more turns make a longer
episode, `UnscrewNut.episode_s`); near the end a firmer pinch lifts it 2 cm. Twisting
needs a squeeze or pushes on the corners (the paper's observed-position policies
unscrew that way), but carrying the nut needs a pinch of
about 0.5 N per finger: without it the fingers slide off. The palm hangs 15 mm lower
than usual, so the thumb reaches the lift without meeting the palm.
Success: off the thread and held by both fingertips >= 10 mm above the thread's end at
the end. Partial: off the thread but not held up. Failure: still on the thread.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dexforce_core.hand import HandCfg
from dexforce_core.tasks.base import Outcome, Task, TaskInfo, Waypoint
from dexforce_core.tasks.kit import STIFF, TIP_RADIUS, joint_value, set_joint, touching_fingers
from dexforce_core.tasks.registry import register

R_FLAT = 0.015  # m, centre to a flat
HALF_H = 0.007  # m, half thickness
MASS = 0.06  # kg
PITCH = 0.0025  # m per turn
THREAD_MU = 0.3  # steel on steel, dry
TURN_DAMPING = 2e-4  # N m s/rad
POST_XY = (0.015, 0.045)
EXIT_Z = 0.022  # m, nut centre height where it leaves the thread
MAX_TURNS = 2.6  # thread length in turns (covers the ood range)
LIFT = 0.02  # m the script lifts
LIFT_MIN = 0.01
# Unrolled thread: pin coordinate u = C_U * turn (m/rad, the thread's pitch radius) and w = lift.
C_U = 0.0092
PIN_R = 0.0015
PIN_MASS = 0.02  # kg, gravity-compensated; MuJoCo scales the channel's contact stiffness with it
THREAD_AT = np.array([0.3, -0.3, 0.1])  # where the hidden channel lives (away from the scene)
HIDDEN = 3
THREAD_BITS = 2  # contype/conaffinity of the channel and pin: they touch only each other
GRASP_Z = EXIT_Z - 0.007  # fingertip-centre height of the pinch
CLEAR = R_FLAT / np.cos(np.radians(30)) + TIP_RADIUS + 0.004  # fingertips clear of the corners
START_S, APPROACH_S = 0.6, 0.4  # s: to above the nut, then down beside it
STROKE_S = 0.8  # s: touch, squeeze and twist
TWIST_S = 0.5  # s: the twist
REGRASP_S = 0.55  # s: let go, swing back round the corners
FINAL_S = 1.6  # s: the lifting pinch, lift and hold at the end
HOLD_SQUEEZE = 2.0  # the lifting pinch presses this much deeper than a twist
STROKE_START, STROKE_END = -30.0, 30.0  # deg, flat angle (index side) from +x
RANGES_DEG = {"default": (0.0, 360.0), "ood": (360.0, 900.0)}


def _slope() -> float:
    return PITCH / (2 * np.pi * C_U)


def _hex_mesh() -> list[float]:
    angles = np.radians(30 + 60 * np.arange(6))
    r = R_FLAT / np.cos(np.radians(30))
    ring = np.stack([r * np.cos(angles), r * np.sin(angles)], axis=1)
    verts = [[x, y, z] for z in (-HALF_H, HALF_H) for x, y in ring]
    return list(np.asarray(verts).ravel())


@register
class UnscrewNut(Task):
    info = TaskInfo(
        name="unscrew_nut",
        fingers=("ff", "th"),
        description="Twist a hex nut off its threaded post with thumb and index in strokes of "
        "60 deg, then lift it.",
        success="nut off the thread and held by both fingertips >= 10 mm above the thread's end",
        partial="nut off the thread but not held up",
        variants=("default", "ood"),
        duration_s=12.0,
    )
    object_names = ("nut",)
    hand_cfg = HandCfg(palm_pos=(0.0, 0.0, 0.10))
    posture = np.array([0.0, 0.3, 1.0, 0.8] + [0, 0.15, 0.3, 0.3] * 2 + [1.25, -0.1, 0.3, 1.4])

    def build(self, spec: mujoco.MjSpec, variant: str) -> None:
        x, y = POST_XY
        spec.add_material(name="steel", rgba=[0.62, 0.64, 0.68, 1])
        world = spec.worldbody
        world.add_geom(
            name="post_base",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[0.012, 0.004, 0],
            pos=[x, y, 0.004],
            material="steel",
        )
        world.add_geom(
            name="post",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[0.009, 0.016, 0],
            pos=[x, y, 0.016],
            rgba=[0.5, 0.5, 0.52, 1],
            contype=0,
            conaffinity=0,
        )
        spec.add_mesh(name="hex_nut", uservert=_hex_mesh())
        nut = world.add_body(name="nut", pos=[x, y, EXIT_Z])
        lift_lo = -PITCH * MAX_TURNS - 0.001
        nut.add_joint(
            name="nut_lift",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0, 0, 1],
            range=[lift_lo, 0.06],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )
        nut.add_joint(
            name="nut_turn", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], damping=TURN_DAMPING
        )
        nut.add_geom(
            name="nut",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname="hex_nut",
            mass=MASS,
            material="steel",
            friction=[0.6, 0.005, 0.0001],
            priority=1,
            **STIFF,
        )
        nut.add_geom(
            name="nut_hole",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[0.0095, HALF_H + 0.0002, 0],
            rgba=[0.2, 0.2, 0.22, 1],
            contype=0,
            conaffinity=0,
            mass=0,
        )
        self._build_thread(spec)

    def _build_thread(self, spec: mujoco.MjSpec) -> None:
        """The unrolled helix: a pin in an inclined channel for turn < 0, a shelf beyond."""
        hidden = dict(
            contype=THREAD_BITS,
            conaffinity=THREAD_BITS,
            group=HIDDEN,
            friction=[THREAD_MU, 0.005, 0.0001],
            **STIFF,
        )
        pin = spec.worldbody.add_body(name="thread_pin", pos=THREAD_AT, gravcomp=1.0)
        pin.add_joint(name="thread_u", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
        pin.add_joint(name="thread_w", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
        pin.add_geom(
            name="thread_pin",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[PIN_R, 0, 0],
            mass=PIN_MASS,
            **hidden,
        )
        u_len = 2 * np.pi * C_U * MAX_TURNS
        s = _slope()
        ang = np.arctan(s)
        half = 0.5 * u_len / np.cos(ang)
        quat = [np.cos(-ang / 2), 0, np.sin(-ang / 2), 0]  # rotate about y so +x climbs +z
        mid = np.array([-u_len / 2, 0, -s * u_len / 2])
        t = 0.002  # half thickness of the flanks
        for name, side in (("thread_low", -1), ("thread_high", 1)):
            off = side * (PIN_R + t + 0.0001) / np.cos(ang)
            spec.worldbody.add_geom(
                name=name,
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[half, 0.004, t],
                pos=THREAD_AT + mid + [0, 0, off],
                quat=quat,
                **hidden,
            )
        # Past the thread's end the nut rests on the top of the post's thread.
        spec.worldbody.add_geom(
            name="thread_end",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.5, 0.004, t],
            pos=THREAD_AT + [0.5, 0, -PIN_R - t - 0.0001],
            **hidden,
        )
        # Joint equalities are regularised with the hinge's own inverse inertia, not the
        # coupled one, and come out very soft; tendon equalities use the true weight.
        for name, joint, coef in (
            ("thread_turn", "nut_turn", C_U),
            ("thread_lift", "nut_lift", 1.0),
        ):
            tendon = spec.add_tendon(name=name)
            tendon.wrap_joint(f"thread_{'u' if joint == 'nut_turn' else 'w'}", 1.0)
            tendon.wrap_joint(joint, -coef)
            spec.add_equality(
                type=mujoco.mjtEq.mjEQ_TENDON, name1=name, data=[0.0] * 12, solref=STIFF["solref"]
            )

    def sample(self, rng: np.random.Generator, variant: str) -> dict:
        lo, hi = RANGES_DEG[variant]
        return {"screwed_deg": float(rng.uniform(lo, hi))}

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, init: dict) -> None:
        turn = -np.radians(init["screwed_deg"])
        lift = PITCH * turn / (2 * np.pi)
        for joint, q in (
            ("nut_turn", turn),
            ("nut_lift", lift),
            ("thread_u", C_U * turn),
            ("thread_w", lift),
        ):
            set_joint(model, data, joint, q)

    def outcome(self, model: mujoco.MjModel, data: mujoco.MjData, init: dict) -> Outcome:
        turn = joint_value(model, data, "nut_turn")
        lift = joint_value(model, data, "nut_lift")
        if turn < 0 and lift < 0.002:
            return Outcome(
                "failure", f"nut still on the thread ({np.degrees(-turn):.0f} deg to go)"
            )
        touching = touching_fingers(model, data, model.body("nut").id)
        if lift >= LIFT_MIN and touching == {"ff", "th"}:
            return Outcome(
                "success", f"nut unscrewed and held {lift * 1000:.0f} mm above the thread"
            )
        return Outcome(
            "partial",
            f"nut unscrewed but not held (lift {lift * 1000:.0f} mm, touching {sorted(touching)})",
        )

    def episode_s(self, init: dict) -> float:
        """12 s, or longer when more strokes are needed (the `ood` turns) than fit at the
        operator's pace."""
        n = len(_strokes(init["screwed_deg"]))
        return max(
            self.info.duration_s, START_S + APPROACH_S + n * (STROKE_S + REGRASP_S) + FINAL_S
        )

    def script(self, init: dict, tips0: np.ndarray, rng: np.random.Generator) -> list[Waypoint]:
        """Strokes of the pinch from flat angle -30 to +30 deg (the first from the nearest
        flat), re-grasping between them, until the nut is 20 deg past the thread's end; near
        the end a firmer pinch on the flats at -30 deg lifts it."""
        squeeze = float(rng.uniform(0.0018, 0.0024))
        strokes = _strokes(init["screwed_deg"])
        duration = self.episode_s(init)
        t_final = duration - FINAL_S
        phi0 = strokes[0][0]
        wps = [
            Waypoint(0.0, tips0),
            Waypoint(START_S, _pinch(phi0, CLEAR, -_drift(*strokes[0]), GRASP_Z + 0.015)),
        ]
        t = START_S + APPROACH_S
        for phi0, phi1 in strokes:
            wps += _stroke(phi0, phi1, squeeze, t)
            wps += _regrasp(wps[-1].t, _drift(phi0, phi1))
            t = wps[-1].t
        hold = _pinch(STROKE_START, R_FLAT + TIP_RADIUS - HOLD_SQUEEZE * squeeze, 0.0, GRASP_Z)
        lift = np.array([0, 0, LIFT])
        return wps + [
            Waypoint(t_final, wps[-1].points),
            Waypoint(t_final + 0.2, hold),
            Waypoint(t_final + 0.4, hold),
            Waypoint(t_final + 1.2, hold + lift),
            Waypoint(duration, hold + lift),
        ]


def _strokes(screwed_deg: float) -> list[tuple[float, float]]:
    """(start, end) flat angles (deg) of the strokes that turn the nut 20 deg past the
    thread's end: from the flat nearest -30 deg (flats lie at -screwed + k 60), then
    full strokes, all ending at +30."""
    flat = (30.0 - screwed_deg) % 60.0 - 30.0
    start = flat if flat <= 20.0 else flat - 60.0
    rest = screwed_deg + 20.0 - (STROKE_END - start)
    full = max(0, int(np.ceil(rest / (STROKE_END - STROKE_START) - 1e-9)))
    return [(start, STROKE_END)] + [(STROKE_START, STROKE_END)] * full


def _pinch(phi_deg: float, radius: float, s: float, z: float) -> np.ndarray:
    """Index and thumb fingertip centres on the flats at angle phi (index side) and phi+180."""
    phi = np.radians(phi_deg)
    n = np.array([np.cos(phi), np.sin(phi), 0.0])
    e = np.array([-np.sin(phi), np.cos(phi), 0.0])
    c = np.array([*POST_XY, z])
    return np.stack([c + radius * n + s * e, c - radius * n - s * e])


def _stroke(phi0: float, phi1: float, squeeze: float, t: float) -> list[Waypoint]:
    """One twist from flat angle phi0 to phi1 (deg), starting at time t: touch, squeeze
    and roll the pinch along with the nut (the contact drifts along the flat by r * angle)."""
    s0 = -_drift(phi0, phi1)
    press = R_FLAT + TIP_RADIUS - squeeze
    wps = [
        Waypoint(t, _pinch(phi0, CLEAR, s0, GRASP_Z)),
        Waypoint(t + 0.2, _pinch(phi0, press, s0, GRASP_Z)),
    ]
    t += STROKE_S - TWIST_S
    steps = max(2, int(np.ceil((phi1 - phi0) / 10.0)))
    for k in range(1, steps + 1):
        phi = phi0 + (phi1 - phi0) * k / steps
        s = s0 - TIP_RADIUS * np.radians(phi - phi0)
        wps.append(Waypoint(t + TWIST_S * k / steps, _pinch(phi, press, s, GRASP_Z)))
    return wps


def _drift(phi0: float, phi1: float) -> float:
    """Where a stroke from phi0 to phi1 (deg) leaves the contact along the flat, m."""
    return -0.5 * TIP_RADIUS * np.radians(phi1 - phi0)


def _regrasp(t: float, s_end: float) -> list[Waypoint]:
    """Let go at the stroke's end straight off the flats (sliding along them would turn
    the nut back) and swing back round the corners to its start."""
    mid = 0.5 * (STROKE_START + STROKE_END)
    return [
        Waypoint(t + 0.27 * REGRASP_S, _pinch(STROKE_END, CLEAR, s_end, GRASP_Z)),
        Waypoint(t + 0.64 * REGRASP_S, _pinch(mid, CLEAR + 0.002, 0.0, GRASP_Z)),
        Waypoint(t + REGRASP_S, _pinch(STROKE_START, CLEAR, 0.0, GRASP_Z)),
    ]
