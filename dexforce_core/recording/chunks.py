"""`ChunkedMcapWriter`: an `mcap.writer.Writer` whose chunks each hold one topic group.

The mcap writer never flushes on its own, and an unfinished chunk is lost on kill -9.
This wrapper buffers messages per topic group (see `topics.TopicSpec.group`), closes a
group's chunk (zstd) when it reaches `chunk_size` bytes, closes every group's chunk at
least every `flush_interval_s` of wall time, and hands each closed chunk to the OS
(`flush`), so a killed process loses at most the last interval. `finish` fsyncs.
"""

from __future__ import annotations

import os
import time
from typing import BinaryIO

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from dexforce_core.recording import topics as tp
from dexforce_core.recording.meta import software_version

_NEVER = 1 << 62  # chunk size the mcap writer never reaches: we close chunks ourselves


class ChunkedMcapWriter:
    """Writes the contract's topics to `stream` (a binary file opened for writing)."""

    def __init__(
        self, stream: BinaryIO, *, chunk_size: int, flush_interval_s: float = float("inf")
    ) -> None:
        self._stream = stream
        self._mcap = Writer(
            stream, chunk_size=_NEVER, compression=CompressionType.ZSTD, enable_data_crcs=True
        )
        self._mcap.start(library=f"dexforce-studio/{software_version()}; {LIBRARY_IDENTIFIER}")
        self._chunk_size = chunk_size
        self._flush_interval_s = flush_interval_s
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[int, int] = {}
        self._buffers: dict[str, list[tuple[int, int, bytes]]] = {}
        self._sizes: dict[str, int] = {}
        self._last_flush = time.monotonic()

    def add(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Queue one message of a contract topic (log and publish time `log_time_ns`)."""
        group = tp.TOPICS[topic].group
        self._buffers.setdefault(group, []).append((self._channel(topic), log_time_ns, data))
        self._sizes[group] = self._sizes.get(group, 0) + len(data)
        if self._sizes[group] >= self._chunk_size:
            self._close_chunk(group)
            self._stream.flush()

    def maybe_flush(self) -> None:
        """Close every open chunk if `flush_interval_s` has passed since the last time."""
        if time.monotonic() - self._last_flush >= self._flush_interval_s:
            self.flush()

    def flush(self) -> None:
        """Close every open chunk and hand the bytes to the OS (survives a killed process)."""
        for group in list(self._buffers):
            self._close_chunk(group)
        self._stream.flush()
        self._last_flush = time.monotonic()

    def add_metadata(self, name: str, record: dict[str, str]) -> None:
        """Write a metadata record now (outside chunks) and hand it to the OS."""
        self._mcap.add_metadata(name, record)
        self._stream.flush()

    def add_attachment(self, name: str, media_type: str, data: bytes, log_time_ns: int = 0) -> None:
        """Write an attachment now and hand it to the OS."""
        self._mcap.add_attachment(log_time_ns, log_time_ns, name, media_type, data)
        self._stream.flush()

    def finish(self) -> None:
        """Close the open chunks, write the summary (indexes, CRCs) and fsync the file."""
        self.flush()
        self._mcap.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())

    def _channel(self, topic: str) -> int:
        channel = self._channels.get(topic)
        if channel is None:
            name = tp.TOPICS[topic].schema_name
            if name not in self._schemas:
                self._schemas[name] = self._mcap.register_schema(
                    name, tp.SCHEMA_ENCODING, tp.schema_text(name)
                )
            channel = self._mcap.register_channel(topic, tp.MESSAGE_ENCODING, self._schemas[name])
            self._channels[topic] = channel
        return channel

    def _close_chunk(self, group: str) -> None:
        messages = self._buffers.pop(group, [])
        self._sizes.pop(group, None)
        if not messages:
            return
        for channel, t_ns, data in messages:
            seq = self._sequence.get(channel, 0)
            self._sequence[channel] = seq + 1
            self._mcap.add_message(channel, t_ns, data, t_ns, seq)
        self._mcap.flush()
