"""The bag readers against the libraries they shortcut: our MCAP record walk yields what
the `mcap` library reads, and the CDR fast paths give what the decoders give."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from ros2_bagmaker import mcap_file

from dexforce_core.interop.ros2_bag import open_bag, stamp_ns
from dexforce_core.interop.ros2_cdr import FastDecoder
from dexforce_core.interop.ros2_messages import TF_MESSAGE

KIND = {
    "geometry_msgs/msg/WrenchStamped": "wrench",
    "sensor_msgs/msg/JointState": "joint_state",
    "sensor_msgs/msg/CompressedImage": "image",
}


def _library(path: Path) -> list[tuple[str, int, bytes]]:
    with open(path, "rb") as fh:
        return [
            (c.topic, m.log_time, m.data)
            for _, c, m in make_reader(fh).iter_messages(log_time_order=False)
        ]


def _rewrite(src: Path, dst: Path, compression: CompressionType, chunked: bool) -> Path:
    """The same messages in another MCAP layout (compression, chunked or not)."""
    with open(src, "rb") as fh, open(dst, "wb") as out:
        reader = make_reader(fh)
        summary = reader.get_summary()
        w = Writer(out, compression=compression, use_chunking=chunked, chunk_size=64 * 1024)
        w.start(profile="ros2")
        ids = {}
        for cid, ch in summary.channels.items():
            s = summary.schemas[ch.schema_id]
            schema = w.register_schema(s.name, s.encoding, s.data)
            ids[cid] = w.register_channel(ch.topic, ch.message_encoding, schema)
        for _, c, m in reader.iter_messages(log_time_order=False):
            w.add_message(ids[c.id], m.log_time, m.data, m.publish_time)
        w.finish()
    return dst


@pytest.mark.parametrize(
    "layout", [None, (CompressionType.ZSTD, True), (CompressionType.LZ4, True),
               (CompressionType.NONE, True), (CompressionType.NONE, False)],
)  # fmt: skip
def test_our_mcap_walk_reads_what_the_library_reads(make_bag, tmp_path, layout) -> None:
    path = mcap_file(make_bag("wonik"))
    if layout is not None:
        path = _rewrite(path, tmp_path / "x.mcap", *layout)
    with open_bag(path) as bag:
        ours = list(bag.messages(bag.topics))
        assert bag.damage is None
        assert {t: i.count for t, i in bag.topics.items()} == {
            t: sum(1 for m in ours if m[0] == t) for t in bag.topics
        }
    assert sorted(ours) == sorted(_library(path)) and len(ours) > 5000


@pytest.mark.parametrize("storage", ["mcap", "rosbag2"])
def test_fast_readers_and_stamps_match_the_decoders(make_bag, storage: str) -> None:
    folder = make_bag("wonik")
    with open_bag(mcap_file(folder) if storage == "mcap" else folder) as bag:
        fast = FastDecoder(bag.decode)
        checked = dict.fromkeys(KIND.values(), 0)
        for i, (topic, _, raw) in enumerate(bag.messages(bag.topics)):
            msgtype = bag.topics[topic].msgtype
            if i % 5 and msgtype != TF_MESSAGE:  # a fifth of them: hundreds of each type
                continue
            decoded = bag.decode(topic, raw)
            if msgtype == TF_MESSAGE:
                assert stamp_ns(raw, 4) == _ns(decoded.transforms[0].header)
                continue
            assert stamp_ns(raw) == _ns(decoded.header)
            kind = KIND[msgtype]
            fast_value = FastDecoder.KINDS[kind][0](raw)
            slow_value = FastDecoder.KINDS[kind][1](decoded)
            _assert_same(fast_value, slow_value)
            checked[kind] += 1
            fast.read(kind, topic, raw)
        assert all(n > 10 for n in checked.values()), checked
        assert all(fast._fast_ok.values()) and len(fast._fast_ok) >= 4


def test_a_disagreeing_fast_reader_is_not_used(make_bag) -> None:
    with open_bag(mcap_file(make_bag("wonik"))) as bag:
        raws = [r for t, _, r in bag.messages(["/ft/ff/wrench"])][:5]

        def lying_decode(topic: str, raw: bytes):  # what a different layout would give
            msg = bag.decode(topic, raw)
            msg.wrench.force.x += 1.0
            return msg

        fast = FastDecoder(lying_decode)
        for raw in raws:
            assert fast.read("wrench", "/ft/ff/wrench", raw)[0] == pytest.approx(
                FastDecoder.KINDS["wrench"][0](raw)[0] + 1.0
            )
        assert fast._fast_ok == {"/ft/ff/wrench": False}


def _ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _assert_same(a, b) -> None:
    if isinstance(a, tuple):
        for x, y in zip(a, b, strict=True):
            _assert_same(x, y)
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
    else:
        assert a == b
