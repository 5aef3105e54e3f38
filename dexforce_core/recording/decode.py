"""JSON messages of the contract's topics -> arrays (the slow, authoritative path).

Used by salvage, by `RecordingReader(validate=True)` and for recordings without the
arrays attachment. Output keys and shapes are those of `RecordingReader.arrays()`.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from dexforce_core.errors import RecordingError
from dexforce_core.recording import topics as tp

Message = tuple[str, int, bytes]
"""(topic, log_time in ns, JSON payload)."""
Names = tuple[str, ...]
Extractor = Callable[[list[dict], Names, Names], dict[str, np.ndarray]]

_PER_FRAME = (*tp.STATE_TOPICS, tp.TF)


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a finite number")


def loads(data: bytes) -> dict:
    """Parse one JSON message; NaN and Infinity (which Python would accept) are rejected."""
    msg = json.loads(data, parse_constant=_reject_constant)
    if not isinstance(msg, dict):
        raise ValueError("message is not a JSON object")
    return msg


def decode_arrays(
    messages: Iterable[Message], fingers: Sequence[str], joint_names: Sequence[str], *, strict: bool
) -> dict[str, np.ndarray]:
    """Arrays of every per-frame topic, frames sorted by time.

    Args:
        messages: the recording's messages (any order); /scene and /events are ignored.
        strict: every per-frame topic present must have a message at every frame time
            (RecordingError otherwise); when False (salvage), keep only the frames that
            every present per-frame topic has.
    """
    by_topic: dict[str, dict[int, bytes]] = {}
    image_ns: list[int] = []
    for topic, t_ns, data in messages:
        if topic == tp.CAMERA:
            image_ns.append(t_ns)
        elif topic in _PER_FRAME:
            seen = by_topic.setdefault(topic, {})
            if t_ns in seen:
                raise RecordingError(f"{topic} has two messages at log time {t_ns} ns")
            seen[t_ns] = data
    if not by_topic.get(tp.FINGERTIPS):
        raise RecordingError(f"no {tp.FINGERTIPS} messages")
    times = _frame_times(by_topic, strict)
    out: dict[str, np.ndarray] = {}
    for topic, extract in _EXTRACTORS.items():
        if topic in by_topic:
            try:
                msgs = [loads(by_topic[topic][t]) for t in times]
                out.update(extract(msgs, tuple(fingers), tuple(joint_names)))
            except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
                schema = tp.TOPICS[topic].schema_name
                raise RecordingError(f"{topic} does not follow {schema}: {exc!r}") from None
    if image_ns:
        out["image_t"] = np.array(sorted(image_ns), dtype=np.int64) / 1e9
    return out


def _frame_times(by_topic: dict[str, dict[int, bytes]], strict: bool) -> list[int]:
    frame_ns = set(by_topic[tp.FINGERTIPS])
    for topic, msgs in by_topic.items():
        if set(msgs) == frame_ns:
            continue
        if strict:
            raise RecordingError(
                f"{topic} has {len(msgs)} messages at times that differ from the "
                f"{len(frame_ns)} frames of {tp.FINGERTIPS}; every frame must carry every topic"
            )
        frame_ns &= set(msgs)
    if not frame_ns:
        raise RecordingError("no frame has a message on every per-frame topic")
    return sorted(frame_ns)


def _array(
    rows: list, shape_tail: tuple[int, ...], what: str, dtype: type = np.float64
) -> np.ndarray:
    arr: np.ndarray = np.array(rows, dtype=dtype)
    if arr.shape[1:] != shape_tail:
        raise ValueError(f"{what} has shape {arr.shape[1:]} per frame, expected {shape_tail}")
    if dtype is np.float64 and not np.isfinite(arr).all():
        raise ValueError(f"{what} has NaN/Inf")
    return arr


def _fingertips(msgs: list[dict], fingers: Names, _joints: Names) -> dict[str, np.ndarray]:
    n = len(fingers)
    for m in (msgs[0], msgs[-1]):
        if sorted(m["fingers"]) != sorted(fingers):
            raise ValueError(f"fingers {sorted(m['fingers'])} differ from metadata {list(fingers)}")
    tips = [[m["fingers"][name] for name in fingers] for m in msgs]
    out = {"t": _array([m["t"] for m in msgs], (), "t")}
    for key in ("x_o", "f", "moment"):
        out[key] = _array([[tip[key] for tip in row] for row in tips], (n, 3), key)
    contact = [[tip["contact"] for tip in row] for row in tips]
    if not all(isinstance(c, bool) for row in contact for c in row):
        raise ValueError("contact flags must be booleans")
    out["contact"] = _array(contact, (n,), "contact", dtype=bool)
    return out


def _joints(msgs: list[dict], _fingers: Names, joint_names: Names) -> dict[str, np.ndarray]:
    names = list(joint_names)
    rows = []
    for m in msgs:
        joints = m["joints"]
        if [j["name"] for j in joints] != names:
            raise ValueError(f"joint names differ from metadata {names}")
        rows.append([(j["position"], j["velocity"], j["effort"]) for j in joints])
    arr = _array(rows, (len(names), 3), "joints")
    return {"q": arr[:, :, 0].copy(), "qd": arr[:, :, 1].copy(), "tau": arr[:, :, 2].copy()}


def _per_finger(field: str, key: str) -> Extractor:
    def extract(msgs: list[dict], fingers: Names, _joints: Names) -> dict[str, np.ndarray]:
        return {key: _array([[m[field][n] for n in fingers] for m in msgs], (len(fingers), 3), key)}

    return extract


def _objects(msgs: list[dict], _fingers: Names, _joints: Names) -> dict[str, np.ndarray]:
    names = [o["name"] for o in msgs[0]["objects"]]
    if len(set(names)) < len(names) or any(
        [o["name"] for o in m["objects"]] != names for m in msgs
    ):
        raise ValueError(f"object names must be unique and the same every frame (first: {names})")
    pos = _array([[o["position"] for o in m["objects"]] for m in msgs], (len(names), 3), "position")
    quat = _array([[o["quat_wxyz"] for o in m["objects"]] for m in msgs], (len(names), 4), "quat")
    out = {}
    for k, n in enumerate(names):
        out[f"objects/{n}/pos"] = pos[:, k].copy()
        out[f"objects/{n}/quat"] = quat[:, k].copy()
    return out


def _transforms(msgs: list[dict], _fingers: Names, _joints: Names) -> dict[str, np.ndarray]:
    children = [tr["child_frame_id"] for tr in msgs[0]["transforms"]]
    links = [i for i, c in enumerate(children) if not c.startswith(tp.OBJECT_FRAME_PREFIX)]
    if not links:
        return {}
    pos_rows, quat_rows = [], []
    for m in msgs:
        trs = m["transforms"]
        if [tr["child_frame_id"] for tr in trs] != children:
            raise ValueError(f"/tf frames change between messages (first: {children})")
        sel = [trs[i] for i in links]
        pos_rows.append(
            [(tr["translation"]["x"], tr["translation"]["y"], tr["translation"]["z"]) for tr in sel]
        )
        quat_rows.append([(r["w"], r["x"], r["y"], r["z"]) for r in (tr["rotation"] for tr in sel)])
    pos = _array(pos_rows, (len(links), 3), "/tf translation")
    quat = _array(quat_rows, (len(links), 4), "/tf rotation")
    out = {}
    for k, i in enumerate(links):
        out[f"links/{children[i]}/pos"] = pos[:, k].copy()
        out[f"links/{children[i]}/quat"] = quat[:, k].copy()
    return out


_EXTRACTORS = {
    tp.FINGERTIPS: _fingertips,
    tp.JOINTS: _joints,
    tp.TARGETS: _per_finger("targets", "targets"),
    tp.OPERATOR: _per_finger("points", "operator"),
    tp.OBJECTS: _objects,
    tp.TF: _transforms,
}
