"""`write_targets`: a recording's force-informed targets x_f = x_o + k_f f, for the real
robot's impedance controller.

Per finger, at the recording's rate, in the hand's base frame: the palm link (the URDFs'
`ah_palm_link` / `palm_link`, whose frame is the studio palm body's), x_b = R_palm^T
(x_f - p_palm) with the palm's pose from the recording's /tf. Two formats, by suffix:

- `.mcap`: one ROS 2 topic per finger, `<prefix>/<finger>` (default
  `/dexforce/targets/ff`, ...), `geometry_msgs/msg/PointStamped` (cdr messages, ros2msg
  schema, written with mcap-ros2-support), `frame_id` the palm frame (the import map's
  for an imported demo, else `palm_link`), readable by `ros2 bag play` and by
  mcap-ros2-support. Log times are the recording's times (plus the source bag's start
  for an imported demo), so `ros2 bag play` sends them at 30 Hz; `header.stamp` is zero,
  which tf2 reads as "latest" and which makes the robot's own bag of the replay time them
  by arrival when it comes back in (`dexforce import --stage replay`).
- `.csv`: a `t_s` column, then `<finger>_x_m`, `_y_m`, `_z_m` per finger.

A recording's trim (Annotate tab) is honoured unless `trim=False`. The file is written
to a temporary name beside `out` and renamed when complete, so a failure leaves nothing.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any

import numpy as np

from dexforce_core.constants import K_F_DEFAULT
from dexforce_core.control import check_k_f, force_informed_targets
from dexforce_core.errors import ConfigError, RecordingError
from dexforce_core.interop.ros2_bag import require
from dexforce_core.interop.ros2_map import TARGET_TOPIC
from dexforce_core.interop.ros2_messages import POINT
from dexforce_core.recording import RecordingReader
from dexforce_core.recording.paths import recording_id_from_path
from dexforce_core.transforms import mat_from_quat

FORMATS = (".mcap", ".csv")
DEFAULT_FRAME = "palm_link"
METADATA_NAME = "dexforce_targets"


def targets_in_palm(arrays: dict[str, np.ndarray], k_f: float) -> tuple[np.ndarray, np.ndarray]:
    """(t (T,) s, x_f in the palm frame (T, n, 3) m) of a recording's arrays."""
    try:
        pos, quat = arrays["links/palm/pos"], arrays["links/palm/quat"]
    except KeyError:
        raise RecordingError("the recording has no palm pose in /tf (links/palm)") from None
    x_f = force_informed_targets(arrays["x_o"], arrays["f"], k_f)
    R = np.stack([mat_from_quat(q) for q in quat])  # (T, 3, 3), palm in world
    x_b = np.einsum("tji,tnj->tni", R, x_f - pos[:, None, :])
    return arrays["t"], x_b


def write_targets(
    recording: Path | str,
    out: Path | str,
    k_f: float = K_F_DEFAULT,
    *,
    frame_id: str | None = None,
    topic_prefix: str = TARGET_TOPIC.rsplit("/", 1)[0],
    trim: bool = True,
) -> dict[str, Any]:
    """Write x_f of `recording` to `out` (.mcap or .csv); returns what was written.

    Raises:
        ConfigError: bad k_f, suffix or topic prefix, or `out` exists.
        RecordingError: the recording cannot be read.
    """
    k_f = check_k_f(k_f)
    out = Path(out)
    if out.suffix not in FORMATS:
        raise ConfigError(f"targets file {out.name}: allowed suffixes {', '.join(FORMATS)}")
    if out.exists():
        raise ConfigError(f"{out} exists; targets files are never overwritten")
    with RecordingReader(recording) as reader:
        meta, arrays = reader.meta, reader.arrays()
        window = reader.trim if trim else None
    t, x_b = targets_in_palm(arrays, k_f)
    if window is not None:
        keep = (t >= window[0]) & (t <= window[1])
        t, x_b = t[keep], x_b[keep]
    ros2 = meta.extra.get("ros2", {}) if isinstance(meta.extra.get("ros2"), dict) else {}
    frame = frame_id or ros2.get("map", {}).get("palm_frame") or DEFAULT_FRAME
    info = {
        "recording": recording_id_from_path(recording),
        "k_f": k_f,
        "frame_id": frame,
        "fingers": list(meta.fingers),
        "frames": len(t),
        "rate_hz": meta.rate_hz,
    }
    tmp = out.with_name(f".{out.name}.partial")
    try:
        if out.suffix == ".csv":
            _write_csv(tmp, t, x_b, meta.fingers)
        else:
            topics = _write_mcap(tmp, t, x_b, meta.fingers, frame, topic_prefix,
                                 int(ros2.get("start_ns", 0)), info)  # fmt: skip
            info["topics"] = topics
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return {"out": str(out), **info}


def _write_csv(path: Path, t: np.ndarray, x_b: np.ndarray, fingers: tuple[str, ...]) -> None:
    with open(path, "x", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", *(f"{f}_{a}_m" for f in fingers for a in "xyz")])
        for ti, row in zip(t, x_b.reshape(len(t), -1), strict=True):
            w.writerow([repr(float(ti)), *(repr(float(v)) for v in row)])
        fh.flush()
        os.fsync(fh.fileno())


def _write_mcap(
    path: Path,
    t: np.ndarray,
    x_b: np.ndarray,
    fingers: tuple[str, ...],
    frame: str,
    prefix: str,
    start_ns: int,
    info: dict[str, Any],
) -> list[str]:
    if not prefix.startswith("/") or prefix.endswith("/") or " " in prefix:
        raise ConfigError(f"topic prefix {prefix!r} must start with '/' and not end with one")
    writer_mod = require("mcap_ros2.writer")
    typestore = require("rosbags.typesys").get_typestore(
        require("rosbags.typesys").Stores.ROS2_HUMBLE
    )
    msgdef, _ = typestore.generate_msgdef(POINT, ros_version=2)
    topics = [f"{prefix}/{f}" for f in fingers]
    with open(path, "xb") as fh:
        writer = writer_mod.Writer(fh)
        schema = writer.register_msgdef(POINT, msgdef)
        header = {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": frame}
        for ti, points in zip(t, x_b, strict=True):
            log_ns = start_ns + int(round(float(ti) * 1e9))
            for topic, (x, y, z) in zip(topics, points.tolist(), strict=True):
                msg = {"header": header, "point": {"x": x, "y": y, "z": z}}
                writer.write_message(topic, schema, msg, log_time=log_ns, publish_time=log_ns)
        writer.add_metadata(METADATA_NAME, {k: str(v) for k, v in info.items()})
        writer.finish()
        fh.flush()
        os.fsync(fh.fileno())
    return topics
