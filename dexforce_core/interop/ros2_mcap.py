"""`McapBag`: a ROS 2 MCAP file (cdr messages, ros2msg schemas), read front to back.

The file's records (opcode, length, body) are walked here with `struct` offsets, and
each chunk is decompressed (zstd, lz4 or none) and checked against its CRC, because a
10-minute bag holds 1.4 M messages and the `mcap` library's stream reader, which parses
every record field by field (message indexes included), was the largest cost of an
import. Schema and channel records go through the library's own readers; message
indexes, attachments and the summary are skipped. Messages are decoded with
mcap-ros2-support.

Topics and counts come from the summary; a file without one (truncated) is read once
to find them. Reading stops at the first damage, which `damage` then describes.
"""

from __future__ import annotations

import io
import logging
import struct
import zlib
from collections.abc import Collection, Iterator
from pathlib import Path
from typing import Any, BinaryIO

from dexforce_core.errors import RecordingError
from dexforce_core.interop.ros2_bag import MCAP_MAGIC, Bag, Message, TopicInfo, require

log = logging.getLogger(__name__)

OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END = 2, 3, 4, 5, 6, 15
_RECORD = struct.Struct("<BQ")  # opcode, body length
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK = struct.Struct("<QQQII")  # start, end, uncompressed size, CRC, compression length


class McapBag(Bag):
    """A ROS 2 MCAP file; see the module docstring."""

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        self._records_mod = require("mcap.records")
        self._data_stream = require("mcap.data_stream").ReadDataStream
        self._end_of_file = require("mcap.exceptions").EndOfFile
        self._factory = require("mcap_ros2.decoder").DecoderFactory()
        self._size = max(path.stat().st_size, 1)
        self._file: BinaryIO | None = None
        self._channels: dict[str, Any] = {}  # topic -> (channel, schema)
        self._decoders: dict[str, Any] = {}
        self._scan()

    def _scan(self) -> None:
        counts = self._summary_counts()
        if counts is None:
            counts = {}
            try:
                for topic, _, _ in self._records(None):
                    counts[topic] = counts.get(topic, 0) + 1
            finally:
                self.close()
        if not self._channels:
            raise RecordingError(f"{self.path}: no readable channel (damage: {self.damage})")
        self.topics = {
            t: TopicInfo("" if schema is None else str(schema.name), counts.get(t, 0))
            for t, (_, schema) in self._channels.items()
        }

    def _summary_counts(self) -> dict[str, int] | None:
        reader_mod = require("mcap.reader")
        try:
            with open(self.path, "rb") as fh:
                summary = reader_mod.make_reader(fh).get_summary()
        except Exception:  # no footer or summary: a truncated file, scanned instead
            return None
        if summary is None or summary.statistics is None:
            return None
        counts = summary.statistics.channel_message_counts
        for channel in summary.channels.values():
            self._channels[channel.topic] = (channel, summary.schemas.get(channel.schema_id))
        return {c.topic: counts.get(c.id, 0) for c in summary.channels.values()}

    def messages(self, topics: Collection[str]) -> Iterator[Message]:
        self.damage = None
        try:
            yield from self._records(set(topics))
        finally:
            self.close()

    def _records(self, topics: set[str] | None) -> Iterator[Message]:
        self._file = fh = open(self.path, "rb")  # noqa: SIM115 - closed by close()
        self._by_id: dict[int, str | None] = {}
        self._schemas: dict[int, Any] = {}
        self._wanted = topics
        try:
            if fh.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                raise RecordingError("no MCAP magic at the start")
            while True:
                op, body = _read_record(fh, self._end_of_file)
                if op == OP_CHUNK:
                    yield from self._walk(_chunk_records(body))
                elif op in (OP_MESSAGE, OP_SCHEMA, OP_CHANNEL):
                    yield from self._walk(_RECORD.pack(op, len(body)) + body)
                elif op in (OP_DATA_END, OP_FOOTER):
                    return
        except Exception as exc:  # corrupt input raises many types; we stop and say where
            if isinstance(exc, self._end_of_file):
                why = "the file ends inside a record (truncated)"
            else:
                why = f"{type(exc).__name__}: {exc}"
            self.damage = f"read stopped at byte {self._tell()}: {why}"
            log.warning("%s: %s", self.path, self.damage)

    def _note(self, record: Any) -> None:
        if isinstance(record, self._records_mod.Schema):
            self._schemas[record.id] = record
            return
        wanted = self._wanted is None or record.topic in self._wanted
        self._by_id[record.id] = record.topic if wanted else None
        self._channels.setdefault(record.topic, (record, self._schemas.get(record.schema_id)))

    def _walk(self, data: bytes) -> Iterator[Message]:
        """The messages of wanted topics among the records in `data`."""
        end, at = len(data), 0
        by_id = self._by_id
        while at < end:
            op, length = _RECORD.unpack_from(data, at)
            body = at + 9
            at = body + length
            if at > end:
                raise RecordingError(f"a record runs past the end of its chunk ({at} > {end})")
            if op == OP_MESSAGE:
                channel, _, log_time, _ = _MESSAGE.unpack_from(data, body)
                topic = by_id.get(channel)
                if topic is not None:
                    yield topic, log_time, data[body + 22 : at]
            elif op in (OP_SCHEMA, OP_CHANNEL):
                cls = self._records_mod.Schema if op == OP_SCHEMA else self._records_mod.Channel
                self._note(cls.read(self._data_stream(io.BytesIO(data[body:at]))))

    def _tell(self) -> int:
        try:
            return self._file.tell() if self._file is not None else 0
        except (OSError, ValueError):
            return 0

    def decode(self, topic: str, raw: bytes) -> Any:
        decoder = self._decoders.get(topic)
        if decoder is None:
            channel, schema = self._channels[topic]
            try:
                decoder = self._factory.decoder_for(channel.message_encoding, schema)
            except Exception as exc:
                raise RecordingError(
                    f"{self.path}: cannot read the schema of {topic}: {exc}"
                ) from None
            if decoder is None:
                enc = "none" if schema is None else schema.encoding
                raise RecordingError(
                    f"{self.path}: {topic} is {channel.message_encoding} with {enc} schemas; "
                    "allowed: cdr messages with ros2msg schemas"
                )
            self._decoders[topic] = decoder
        try:
            return decoder(raw)
        except Exception as exc:
            raise RecordingError(f"{self.path}: cannot decode a {topic} message: {exc}") from None

    def fraction_read(self) -> float:
        return min(self._tell() / self._size, 1.0)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def _read_record(fh: BinaryIO, end_of_file: type[Exception]) -> tuple[int, bytes]:
    """The next record's opcode and body (message indexes and the like are skipped
    by the caller, but still read: a sequential file is read front to back)."""
    head = fh.read(_RECORD.size)
    if len(head) < _RECORD.size:
        raise end_of_file()
    op, length = _RECORD.unpack(head)
    if op not in (OP_CHUNK, OP_MESSAGE, OP_SCHEMA, OP_CHANNEL):
        fh.seek(length, io.SEEK_CUR)
        return op, b""
    body = fh.read(length)
    if len(body) < length:
        raise end_of_file()
    return op, body


def _chunk_records(body: bytes) -> bytes:
    """A chunk record's contents, decompressed and checked against its CRC."""
    _, _, size, crc, n = _CHUNK.unpack_from(body, 0)
    compression = body[_CHUNK.size : _CHUNK.size + n].decode()
    (length,) = struct.unpack_from("<Q", body, _CHUNK.size + n)
    start = _CHUNK.size + n + 8
    records = body[start : start + length]
    if len(records) != length:
        raise RecordingError("a chunk is shorter than it says (the file is corrupt)")
    if compression == "zstd":
        data = require("zstandard").decompress(records, size)
    elif compression == "lz4":
        data = require("lz4.frame").decompress(records)
    elif compression == "":
        data = records
    else:
        raise RecordingError(f"chunk compression {compression!r}; allowed: zstd, lz4, none")
    if crc != 0 and zlib.crc32(data) != crc:
        raise RecordingError("a chunk fails its CRC check (the file is corrupt)")
    return data
