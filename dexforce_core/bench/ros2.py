"""`dexforce bench ros2`: import speed and peak memory of a long real-robot bag (`run()`).

The bag (a ROS 2 MCAP, zstd chunks, as rosbag2's MCAP storage writes it) holds what an
Allegro setup records: /joint_states at 100 Hz (the 16 hand joints under the Wonik
driver's names, shuffled, and 6 arm joints; empty velocity and effort), four
WrenchStamped fingertip sensors at 500 Hz, /tf at 100 Hz and /tf_static, and the wrist
camera at 30 Hz (640x480 JPEG, ~40 kB). The joints sweep smoothly through their ranges
and the forces rise and fall. Each message type is serialised once with rosbags and then only
its stamp and numbers are written into copies, which makes 1.4 M messages in seconds.

The import runs in a fresh process (its peak RSS is its own), on the whole bag and on
its first minute: equal peaks mean memory does not grow with the bag's length (the
rest of the difference is the recording's arrays, ~2 kB a frame, which the writer keeps
for the arrays attachment). Figures: bag seconds per wall second, peak RSS (MiB), bag
size, frames, images, wall and CPU times (on a shared machine the wall time includes
waiting for a core: bag seconds per CPU second is the figure that does not depend on the
others' load) and the load average.
"""

from __future__ import annotations

import functools
import heapq
import io
import multiprocessing as mp
import os
import resource
import shutil
import struct
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from PIL import Image

from dexforce_core.interop.ros2_bag import require
from dexforce_core.interop.ros2_map import load_map

JOINT_HZ, WRENCH_HZ, IMAGE_HZ = 100.0, 500.0, 30.0
IMAGE_WH = (640, 480)
IMAGE_POOL = 300
EPOCH_NS = 1_700_000_000_000_000_000
WRENCH = "/ft/{f}/wrench"
CAMERA = "/camera/color/image_raw/compressed"
Msg = tuple[int, str, bytes]  # (log ns, topic, CDR)


class _Templates:
    """CDR messages serialised once by rosbags; `stamp` and the numbers are patched."""

    def __init__(self, pool: int = IMAGE_POOL) -> None:
        self.pool = pool
        self._build()

    def _build(self) -> None:
        ts_mod = require("rosbags.typesys")
        self.ts = ts_mod.get_typestore(ts_mod.Stores.ROS2_HUMBLE)
        T = self.ts.types
        H, Tm = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
        self.header = lambda frame: H(stamp=Tm(sec=1, nanosec=2), frame_id=frame)
        self.names = list(load_map(preset="wonik_ros2").joints) + [f"arm_{i}" for i in range(6)]
        np.random.default_rng(0).shuffle(self.names)
        sentinel = np.arange(len(self.names)) + 0.123456789
        js = T["sensor_msgs/msg/JointState"](
            header=self.header(""), name=self.names, position=sentinel,
            velocity=np.zeros(0), effort=np.zeros(0),
        )  # fmt: skip
        self.joint = self._cdr(js)
        self.joint_at = self.joint.find(struct.pack("<d", sentinel[0]))
        V, W = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Wrench"]
        zero = V(x=0.0, y=0.0, z=0.0)
        wrench = W(force=V(x=0.5, y=0.0, z=0.0), torque=zero)
        ws = T["geometry_msgs/msg/WrenchStamped"](header=self.header("ft_sensor"), wrench=wrench)
        self.wrench = self._cdr(ws)
        self.wrench_at = self.wrench.find(struct.pack("<d", 0.5))

    def _cdr(self, msg: object) -> bytes:
        return bytes(self.ts.serialize_cdr(msg, msg.__msgtype__))  # type: ignore[attr-defined]

    def msgdef(self, msgtype: str) -> str:
        return self.ts.generate_msgdef(msgtype, ros_version=2)[0]

    def tf(self, static: bool) -> bytes:
        T = self.ts.types
        V, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
        links = ["ah_link_04", "ah_link_14", "ah_link_24", "ah_link_34"] if static else [
            f"ah_link_{k}{i}" for k in range(4) for i in range(4)
        ]  # fmt: skip
        transforms = [
            T["geometry_msgs/msg/TransformStamped"](
                header=self.header("ah_palm_link"), child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=V(x=0.0, y=0.0, z=0.0267), rotation=Q(x=0, y=0, z=0, w=1)
                ),
            )
            for child in links
        ]  # fmt: skip
        return self._cdr(T["tf2_msgs/msg/TFMessage"](transforms=transforms))

    @functools.cached_property
    def images(self) -> list[bytes]:
        """`pool` different JPEGs of a moving scene with sensor noise (~40 kB each, like a
        camera's; more of them than one chunk holds, so zstd cannot fold repeats)."""
        T = self.ts.types
        yy, xx = np.mgrid[0 : IMAGE_WH[1], 0 : IMAGE_WH[0]]
        noise = np.random.default_rng(0).normal(0.0, 6.0, (*xx.shape, 3))
        out = []
        for k in range(self.pool):
            img = np.stack([(xx + 8 * k) % 256, (yy + 3 * k) % 256, (xx + yy) % 200], -1)
            img = np.clip(img + np.roll(noise, 7 * k, axis=1), 0, 255).astype(np.uint8)
            buf = io.BytesIO()
            Image.fromarray(img).save(buf, format="JPEG", quality=80)
            msg = T["sensor_msgs/msg/CompressedImage"](
                header=self.header("camera"), format="jpeg",
                data=np.frombuffer(buf.getvalue(), np.uint8),
            )  # fmt: skip
            out.append(self._cdr(msg))
        return out


STAMP_SENTINEL = struct.pack("<iI", 1, 2)  # the templates' header stamp, 1.000000002 s


def _stamped(template: bytes, t_ns: int) -> bytes:
    """`template` with every header stamp set to `t_ns`."""
    raw = bytearray(template)
    at = raw.find(STAMP_SENTINEL)
    while at >= 0:
        struct.pack_into("<iI", raw, at, t_ns // 1_000_000_000, t_ns % 1_000_000_000)
        at = raw.find(STAMP_SENTINEL, at + 8)
    return bytes(raw)


def _joint_stream(tp: _Templates, seconds: float) -> Iterator[Msg]:
    n = len(tp.names)
    phase = np.arange(n) * 0.7
    for k in range(int(seconds * JOINT_HZ)):
        t_ns = EPOCH_NS + round(k * 1e9 / JOINT_HZ)
        raw = bytearray(_stamped(tp.joint, t_ns))
        q = 0.4 + 0.3 * np.sin(2 * np.pi * 0.2 * k / JOINT_HZ + phase)
        struct.pack_into(f"<{n}d", raw, tp.joint_at, *q)
        yield t_ns + 3_000_000, "/joint_states", bytes(raw)


def _wrench_stream(tp: _Templates, finger: int, seconds: float) -> Iterator[Msg]:
    topic = WRENCH.format(f=("ff", "mf", "rf", "th")[finger])
    for k in range(int(seconds * WRENCH_HZ)):
        t_ns = EPOCH_NS + round(k * 1e9 / WRENCH_HZ) + 100_000 * finger
        raw = bytearray(_stamped(tp.wrench, t_ns))
        f = max(0.0, 2.0 * np.sin(2 * np.pi * 0.3 * k / WRENCH_HZ + finger))
        struct.pack_into("<6d", raw, tp.wrench_at, 0.1, -0.2, f, 0.001, 0.002, 0.0)
        yield t_ns + 2_000_000, topic, bytes(raw)


def _tf_stream(tp: _Templates, seconds: float) -> Iterator[Msg]:
    template = tp.tf(static=False)
    for k in range(int(seconds * JOINT_HZ)):
        t_ns = EPOCH_NS + round(k * 1e9 / JOINT_HZ)
        yield t_ns + 4_000_000, "/tf", _stamped(template, t_ns)


def _image_stream(pool: list[bytes], seconds: float) -> Iterator[Msg]:
    for k in range(int(seconds * IMAGE_HZ)):
        t_ns = EPOCH_NS + round(k * 1e9 / IMAGE_HZ)
        yield t_ns + 5_000_000, CAMERA, _stamped(pool[k % len(pool)], t_ns)


TYPES = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    CAMERA: "sensor_msgs/msg/CompressedImage",
    **{WRENCH.format(f=f): "geometry_msgs/msg/WrenchStamped" for f in ("ff", "mf", "rf", "th")},
}


def write_bag(path: Path, seconds: float, tp: _Templates | None = None) -> int:
    """Write the benchmark's bag (see the module docstring); returns its message count."""
    writer_mod = require("mcap.writer")
    tp = tp or _Templates()
    pool = tp.images
    streams = [
        _joint_stream(tp, seconds), _tf_stream(tp, seconds), _image_stream(pool, seconds),
        *(_wrench_stream(tp, k, seconds) for k in range(4)),
    ]  # fmt: skip
    n = 0
    with open(path, "wb") as fh:
        w = writer_mod.Writer(fh, chunk_size=1 << 20, compression=writer_mod.CompressionType.ZSTD)
        w.start(profile="ros2", library="dexforce bench ros2")
        channels = {}
        for topic, msgtype in TYPES.items():
            schema = w.register_schema(msgtype, "ros2msg", tp.msgdef(msgtype).encode())
            channels[topic] = w.register_channel(topic, "cdr", schema)
        static = _stamped(tp.tf(static=True), EPOCH_NS)
        w.add_message(channels["/tf_static"], EPOCH_NS, static, EPOCH_NS)
        for log_ns, topic, raw in heapq.merge(*streams):
            w.add_message(channels[topic], log_ns, raw, log_ns)
            n += 1
        w.finish()
    return n + 1


BENCH_MAP = {"preset": "wonik_ros2", "image": {"topic": CAMERA}}


def _import_in_child(bag: str, out: str, queue: mp.Queue) -> None:
    from dexforce_core.interop.ros2_import import import_bag

    t0, cpu0 = time.perf_counter(), time.process_time()
    result = import_bag(bag, out, map=BENCH_MAP)
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    queue.put({"wall_s": wall, "cpu_s": cpu, "peak_rss_mib": peak_kib / 1024,
               "frames": result["frames"], "images": result["images"]})  # fmt: skip


def _import(bag: Path, out: Path) -> dict:
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_import_in_child, args=(str(bag), str(out), queue))
    proc.start()
    result = queue.get(timeout=3600)
    proc.join()
    return result


def run(quick: bool = False, minutes: float = 10.0) -> dict:
    """Write a bag of `minutes` (4 s with `quick`) and its first minute; import both."""
    seconds = 4.0 if quick else 60.0 * minutes
    short = min(60.0, seconds / 2)
    tmp = Path(tempfile.mkdtemp(prefix="bench-ros2-"))
    try:
        t0 = time.perf_counter()
        templates = _Templates(pool=12 if quick else IMAGE_POOL)
        n_msgs = write_bag(tmp / "long.mcap", seconds, templates)
        write_bag(tmp / "short.mcap", short, templates)
        write_s = time.perf_counter() - t0
        long = _import(tmp / "long.mcap", tmp / "data")
        first = _import(tmp / "short.mcap", tmp / "data")
        size = (tmp / "long.mcap").stat().st_size
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {
        "bag_s": seconds,
        "bag_mib": round(size / 2**20, 1),
        "messages": n_msgs,
        "frames": long["frames"],
        "images": long["images"],
        "import_wall_s": round(long["wall_s"], 1),
        "import_cpu_s": round(long["cpu_s"], 1),
        "bag_s_per_wall_s": round(seconds / long["wall_s"], 2),
        "bag_s_per_cpu_s": round(seconds / long["cpu_s"], 2),
        "peak_rss_mib": round(long["peak_rss_mib"], 1),
        f"peak_rss_mib_first_{short:g}s": round(first["peak_rss_mib"], 1),
        "write_bag_s": round(write_s, 1),
        "loadavg": [round(x, 2) for x in os.getloadavg()],
    }
