"""Ground truth from a simulated demo, and real ROS 2 bags written from it with rosbags.

`simulate(task, seed)` runs the task's scripted kinesthetic demo and keeps every physics
step: joint angles, the fingertip forces and moments in the world (`Hand.wrench`: what
the tip exerts on the environment), and, by forward kinematics of those angles on a
separate `MjData`, the distal links' poses and the fingertip points.

`write_bag(truth, spec, folder)` records that as a real Allegro setup would, with every
perturbation of issue 13 (each can be switched off in `BagSpec`):
- /joint_states at 100 Hz, the joints shuffled and named as the driver names them, six
  extra arm joints, empty velocity and effort, stamps jittered by 2-5 ms off the grid
  (each message holds the angles at its own stamp);
- one WrenchStamped topic per sensor at 500 Hz in the sensor frame (mounted with
  `mount_rpy` on the distal link), the sign of the map's convention, a bias and noise;
- /tf (the URDF's movable joints, as robot_state_publisher does from the joint states)
  and /tf_static (fixed joints, and the object where the task's reset puts it);
- JPEG CompressedImages at 30 Hz whose grey level encodes their index;
- log times 2-5 ms after the stamps (monotone per topic), one message of each of
  /joint_states, the first wrench topic and the camera dropped.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from urdf_chain import edges, link_in, quat_wxyz, rot_rpy, urdf

from dexforce_core.kinds import FINGERS
from dexforce_core.tasks import OperatorScript, TaskEnv

EPOCH_NS = 1_700_000_000_123_456_789
ARM_JOINTS = tuple(f"arm_joint_{i}" for i in range(1, 7))
TS = get_typestore(Stores.ROS2_HUMBLE)
T = TS.types


@dataclass
class Truth:
    """A simulated demo at every physics step; per-finger arrays are in FINGERS order."""

    task: str
    init: dict
    t: np.ndarray  # (N,) s
    q: np.ndarray  # (N, 16) rad, studio joint order
    f_w: np.ndarray  # (N, 4, 3) N, world: force the tip exerts on the environment
    m_w: np.ndarray  # (N, 4, 3) N m
    R_d: np.ndarray  # (N, 4, 3, 3) distal links, world
    p_d: np.ndarray  # (N, 4, 3)
    tips: np.ndarray  # (N, 4, 3) m, world: the {f}_tip sites
    R_palm: np.ndarray
    p_palm: np.ndarray
    object_pos: np.ndarray  # where the task's reset puts its object, world
    object_quat: np.ndarray

    def at(self, key: str, t: np.ndarray | float) -> np.ndarray:
        """Array `key` linearly interpolated at times `t` (s)."""
        a = getattr(self, key)
        flat = a.reshape(len(self.t), -1)
        t = np.atleast_1d(np.asarray(t, float))
        out = np.stack([np.interp(t, self.t, flat[:, j]) for j in range(flat.shape[1])], axis=-1)
        return out.reshape(len(t), *a.shape[1:])


def simulate(task: str = "grasp_battery", seed: int = 0) -> Truth:
    env = TaskEnv(task)
    env.reset(seed=seed)
    op = env.use_operator()
    script = OperatorScript.start(env, seed)
    hand, model = env.hand, env.model
    rows: list[tuple] = []

    def capture(t: float) -> None:
        op.set_goal(script.goal(t))
        f, m = hand.wrench(env.data, hand.all)
        rows.append((env.data.time, hand.q(env.data), f.copy(), m.copy()))

    n_frames = int(round(env.task.episode_s(env.init) / env.frame_dt))
    env.step(n_frames * env.steps_per_frame, capture)
    t, q, f, m = (np.array(c) for c in zip(*rows, strict=True))
    fk = mujoco.MjData(model)
    distal = [model.body(f"{f}_distal").id for f in FINGERS]
    R_d, p_d, tips = [], [], []
    for qi in q:
        fk.qpos[hand.qpos_adr] = qi
        mujoco.mj_kinematics(model, fk)
        R_d.append(fk.xmat[distal].reshape(4, 3, 3).copy())
        p_d.append(fk.xpos[distal].copy())
        tips.append(fk.site_xpos[hand.all.tip_site].copy())
    env.task.reset(model, fk, env.init)  # the object where the reset puts it
    mujoco.mj_kinematics(model, fk)
    body, palm = model.body(env.task.object_names[0]).id, model.body("palm").id
    return Truth(
        task, dict(env.init), t, q, f, m, np.array(R_d), np.array(p_d), np.array(tips),
        fk.xmat[palm].reshape(3, 3).copy(), fk.xpos[palm].copy(),
        fk.xpos[body].copy(), fk.xquat[body].copy(),
    )  # fmt: skip


def still_truth(duration_s: float = 2.0, press_n: float = 1.5) -> Truth:
    """A hand holding still, each fingertip pressing `press_n` down after 1 s: a quick
    ground truth (no simulation) for tests of the plumbing rather than the numbers."""
    from dexforce_core.hand import HandCfg, build_hand_spec
    from dexforce_core.hand.hand import Hand
    from dexforce_core.tasks.base import Task

    model = build_hand_spec(HandCfg(table=False)).compile()
    hand, data = Hand(model), mujoco.MjData(model)
    data.qpos[hand.qpos_adr] = Task.posture
    mujoco.mj_kinematics(model, data)
    t = np.linspace(0.0, duration_s, int(duration_s * 480) + 1)
    n = len(t)
    distal = [model.body(f"{f}_distal").id for f in FINGERS]
    f_w = np.zeros((n, 4, 3))
    f_w[t > 1.0, :, 2] = -press_n
    palm = model.body("palm").id
    tile = lambda a: np.tile(a, (n,) + (1,) * a.ndim)  # noqa: E731
    return Truth(
        "none", {}, t, tile(Task.posture), f_w, np.zeros((n, 4, 3)),
        tile(data.xmat[distal].reshape(4, 3, 3)), tile(data.xpos[distal]),
        tile(data.site_xpos[hand.all.tip_site]), data.xmat[palm].reshape(3, 3).copy(),
        data.xpos[palm].copy(), np.zeros(3), np.array([1.0, 0, 0, 0]),
    )  # fmt: skip


def driver_joint_names(preset: str) -> dict[str, str]:
    """Studio joint -> the driver's name, by the rules of issue 13 (not the presets)."""
    if preset == "wonik_ros2":  # ah_joint0k -> thjk, 1k -> ff, 2k -> mf, 3k -> rf
        order = ("th", "ff", "mf", "rf")
        return {f"{f}j{k}": f"ah_joint{order.index(f)}{k}" for f in FINGERS for k in range(4)}
    # joint_0.0 .. joint_15.0: index 0-3, middle 4-7, ring 8-11, thumb 12-15
    base = {"ff": 0, "mf": 4, "rf": 8, "th": 12}
    return {f"{f}j{k}": f"joint_{base[f] + k}.0" for f in FINGERS for k in range(4)}


@dataclass(frozen=True)
class BagSpec:
    """What `write_bag` records (see the module docstring)."""

    urdf: str = "wonik_ros2"  # the driver whose /tf frames are published
    names: dict[str, str] = field(default_factory=lambda: driver_joint_names("wonik_ros2"))
    joint_topic: str = "/joint_states"
    wrench: dict[str, str] = field(
        default_factory=lambda: {"ff": "/ft/ff/wrench", "th": "/ft/th/wrench"}
    )
    mount_rpy: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    convention: str = "environment_on_tip"
    bias: tuple[float, ...] = (0.8, -0.5, 1.2, 0.01, -0.02, 0.015)
    noise_n: float = 0.03
    noise_nm: float = 0.0005
    image_topic: str | None = "/wrist_camera/image/compressed"
    image_px: tuple[int, int] = (320, 240)
    tf: bool = True
    object_frame: str | None = "battery"
    jitter: bool = True
    drop: bool = True
    zero_image_stamps: bool = False
    duration_s: float | None = None
    storage: str = "mcap"
    seed: int = 0
    backwards: str | None = None  # a topic whose `backwards_at`-th stamp goes back 1 ms
    backwards_at: int = 1500


def write_bag(truth: Truth, spec: BagSpec, folder: Path, extra: list | None = None) -> Path:
    """Write the rosbag2 folder `folder`; returns it (its MCAP is `mcap_file(folder)`).
    `extra`: more (log ns, topic, msgtype, CDR bytes) messages, e.g. `point_messages`."""
    rng = np.random.default_rng(spec.seed)
    end = truth.t[-1] if spec.duration_s is None else min(spec.duration_s, truth.t[-1])
    msgs: list[tuple[int, str, str, bytes]] = []
    joint_t = _times(100.0, end, rng, spec.jitter)
    msgs += _joint_states(truth, spec, joint_t, rng)
    for k, (f, topic) in enumerate(spec.wrench.items()):
        wrench_t = np.arange(0.0, end, 1 / 500.0) + 0.00037 * (k + 1)
        msgs += _wrenches(truth, spec, f, topic, wrench_t[wrench_t <= end], rng)
    if spec.tf:
        msgs += _tf(truth, spec, joint_t, rng)
    if spec.image_topic:
        msgs += _images(spec, _times(30.0, end, rng, spec.jitter), rng)
    msgs = _drop_and_break(msgs, spec) + list(extra or [])
    msgs.sort(key=lambda m: m[0])
    plugin = StoragePlugin.MCAP if spec.storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(folder, version=9, storage_plugin=plugin) as writer:
        conns: dict = {}
        for log_ns, topic, msgtype, data in msgs:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=TS)
            writer.write(conns[topic], log_ns, data)
    return folder


def mcap_file(folder: Path) -> Path:
    return folder / f"{folder.name}.mcap"


def _times(hz: float, end: float, rng: np.random.Generator, jitter: bool) -> np.ndarray:
    t = np.arange(0.0, end, 1.0 / hz)
    if jitter:  # 2-5 ms either way; the first stays at 0
        t[1:] += rng.choice([-1.0, 1.0], len(t) - 1) * rng.uniform(0.002, 0.005, len(t) - 1)
    return t[(t >= 0) & (t <= end)]


def _log_ns(stamps_ns: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Receive times: 2-5 ms after the stamps, never earlier than the previous one."""
    log = stamps_ns + rng.integers(2_000_000, 5_000_000, len(stamps_ns))
    return np.maximum.accumulate(log + np.arange(len(log)))  # strictly increasing


def _stamp(t_ns: int):
    return T["builtin_interfaces/msg/Time"](sec=int(t_ns // 10**9), nanosec=int(t_ns % 10**9))


def _header(t_ns: int, frame: str = ""):
    return T["std_msgs/msg/Header"](stamp=_stamp(t_ns), frame_id=frame)


def _ns(t: np.ndarray) -> np.ndarray:
    return EPOCH_NS + np.round(np.asarray(t) * 1e9).astype(np.int64)


def _joint_states(truth: Truth, spec: BagSpec, t: np.ndarray, rng) -> list:
    studio = [f"{f}j{k}" for f in FINGERS for k in range(4)]
    names = [spec.names[j] for j in studio] + list(ARM_JOINTS)
    order = rng.permutation(len(names))
    q = truth.at("q", t)
    out = []
    for stamp, log, qi in zip(_ns(t), _log_ns(_ns(t), rng), q, strict=True):
        values = np.concatenate([qi, rng.uniform(-1, 1, len(ARM_JOINTS))])
        msg = T["sensor_msgs/msg/JointState"](
            header=_header(stamp), name=[names[i] for i in order],
            position=values[order], velocity=np.zeros(0), effort=np.zeros(0),
        )  # fmt: skip
        out.append((int(log), spec.joint_topic, "sensor_msgs/msg/JointState", _cdr(msg)))
    return out


def sensor_rotation(truth_R_d: np.ndarray, rpy: tuple[float, float, float]) -> np.ndarray:
    """World orientation of a sensor mounted with `rpy` on a distal link (..., 3, 3)."""
    return truth_R_d @ rot_rpy(rpy)


def _wrenches(truth: Truth, spec: BagSpec, f: str, topic: str, t: np.ndarray, rng) -> list:
    i = FINGERS.index(f)
    R_s = sensor_rotation(truth.at("R_d", t)[:, i], spec.mount_rpy.get(f, (0.0, 0.0, 0.0)))
    sign = 1.0 if spec.convention == "tip_on_environment" else -1.0
    f_s = sign * np.einsum("nji,nj->ni", R_s, truth.at("f_w", t)[:, i])  # R^T f
    m_s = sign * np.einsum("nji,nj->ni", R_s, truth.at("m_w", t)[:, i])
    w = np.concatenate([f_s, m_s], axis=1) + np.asarray(spec.bias)
    w[:, :3] += rng.normal(0.0, spec.noise_n, (len(t), 3))
    w[:, 3:] += rng.normal(0.0, spec.noise_nm, (len(t), 3))
    V, W = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Wrench"]
    out = []
    for stamp, log, row in zip(_ns(t), _log_ns(_ns(t), rng), w, strict=True):
        wrench = W(force=V(x=row[0], y=row[1], z=row[2]), torque=V(x=row[3], y=row[4], z=row[5]))
        msg = T["geometry_msgs/msg/WrenchStamped"](
            header=_header(stamp, f"{f}_ft_sensor"), wrench=wrench
        )
        out.append((int(log), topic, "geometry_msgs/msg/WrenchStamped", _cdr(msg)))
    return out


def _transform(parent: str, child: str, t_ns: int, p: np.ndarray, q_wxyz: np.ndarray):
    V, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    return T["geometry_msgs/msg/TransformStamped"](
        header=_header(t_ns, parent), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=V(x=p[0], y=p[1], z=p[2]),
            rotation=Q(x=q_wxyz[1], y=q_wxyz[2], z=q_wxyz[3], w=q_wxyz[0]),
        ),
    )  # fmt: skip


def _tf(truth: Truth, spec: BagSpec, t: np.ndarray, rng) -> list:
    studio = [f"{f}j{k}" for f in FINGERS for k in range(4)]
    urdf_names = driver_joint_names(spec.urdf)
    TF = T["tf2_msgs/msg/TFMessage"]
    static = [e for e in edges(spec.urdf, {}) if e[4]]
    transforms = [_transform(p, c, EPOCH_NS, pos, q) for p, c, pos, q, _ in static]
    if spec.object_frame:
        transforms.append(_object_transform(truth, spec))
    out = [(EPOCH_NS, "/tf_static", "tf2_msgs/msg/TFMessage", _cdr(TF(transforms=transforms)))]
    q = truth.at("q", t)
    for stamp, log, qi in zip(_ns(t), _log_ns(_ns(t), rng), q, strict=True):
        angles = {urdf_names[j]: qi[k] for k, j in enumerate(studio)}
        moving = [e for e in edges(spec.urdf, angles) if not e[4]]
        msg = TF(transforms=[_transform(p, c, int(stamp), pos, qq) for p, c, pos, qq, _ in moving])
        out.append((int(log), "/tf", "tf2_msgs/msg/TFMessage", _cdr(msg)))
    return out


def palm_link(preset: str) -> str:
    return "ah_palm_link" if preset == "wonik_ros2" else "palm_link"


def _object_transform(truth: Truth, spec: BagSpec):
    """The object in the URDF's root link (the palm, or the link holding it)."""
    palm = palm_link(spec.urdf)
    roots = {j["parent"] for j in urdf(spec.urdf)["joints"]} - {
        j["child"] for j in urdf(spec.urdf)["joints"]
    }
    root = roots.pop()
    R_rp, p_rp = link_in(spec.urdf, {}, palm, root) if root != palm else (np.eye(3), np.zeros(3))
    R_o = truth.R_palm.T @ _mat(truth.object_quat)
    p_o = truth.R_palm.T @ (truth.object_pos - truth.p_palm)
    return _transform(root, spec.object_frame, EPOCH_NS, R_rp @ p_o + p_rp, quat_wxyz(R_rp @ R_o))


def _mat(q: np.ndarray) -> np.ndarray:
    out = np.empty(9)
    mujoco.mju_quat2Mat(out, np.asarray(q, float))
    return out.reshape(3, 3)


def image_level(index: int) -> int:
    """The grey level of image `index` (what the tests read back)."""
    return 20 + (index * 37) % 216


def _images(spec: BagSpec, t: np.ndarray, rng) -> list:
    out = []
    nominal = np.round(t * 30.0).astype(int)
    for stamp, log, k in zip(_ns(t), _log_ns(_ns(t), rng), nominal, strict=True):
        img = np.full((spec.image_px[1], spec.image_px[0], 3), image_level(int(k)), np.uint8)
        buf = io.BytesIO()
        Image.fromarray(img).save(buf, format="JPEG", quality=90)
        header = _header(0 if spec.zero_image_stamps else int(stamp), "wrist_camera")
        msg = T["sensor_msgs/msg/CompressedImage"](
            header=header, format="jpeg", data=np.frombuffer(buf.getvalue(), np.uint8)
        )
        out.append((int(log), spec.image_topic, "sensor_msgs/msg/CompressedImage", _cdr(msg)))
    return out


def point_messages(topic: str, log_ns: np.ndarray, points: np.ndarray, frame: str) -> list:
    """PointStamped messages with zero stamps (as `dexforce targets` writes them)."""
    P, PS = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/PointStamped"]
    out = []
    for t, p in zip(log_ns, points, strict=True):
        msg = PS(header=_header(0, frame), point=P(x=p[0], y=p[1], z=p[2]))
        out.append((int(t), topic, "geometry_msgs/msg/PointStamped", _cdr(msg)))
    return out


def _drop_and_break(msgs: list, spec: BagSpec) -> list:
    """Drop one message of /joint_states, the first wrench topic and the camera; make
    `spec.backwards`'s `backwards_at`-th stamp go back by 1 ms."""
    seen: dict[str, int] = {}
    victims = {spec.joint_topic: 137}
    if spec.wrench:
        victims[next(iter(spec.wrench.values()))] = 1001
    if spec.image_topic:
        victims[spec.image_topic] = 50
    out = []
    for m in sorted(msgs, key=lambda m: m[0]):
        i = seen[m[1]] = seen.get(m[1], -1) + 1
        if spec.drop and victims.get(m[1]) == i:
            continue
        if m[1] == spec.backwards and i == spec.backwards_at:
            m = (m[0], m[1], m[2], _shift_stamp(m[3], -1_000_000 - _period_ns(m[1], spec)))
        out.append(m)
    return out


def _period_ns(topic: str, spec: BagSpec) -> int:
    return 10_000_000 if topic == spec.joint_topic else 2_000_000


def _shift_stamp(raw: bytes, delta_ns: int) -> bytes:
    msg = TS.deserialize_cdr(raw, "geometry_msgs/msg/WrenchStamped")
    t = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec + delta_ns
    msg.header.stamp = _stamp(t)
    return _cdr(msg)


def _cdr(msg) -> bytes:
    return bytes(TS.serialize_cdr(msg, msg.__msgtype__))
