"""Strict byte-level check of an untrusted MCAP file (uploads): framing, sections and CRCs.

With the data-section CRC (in DataEnd), the summary CRC (in the Footer), the fixed
sizes of DataEnd and Footer and the magic at both ends, every byte of a file written by
`RecordingWriter` is covered: any truncation or byte flip is reported. Files without
these CRCs are rejected, since they cannot be checked.
"""

from __future__ import annotations

import struct
import zlib

from mcap.opcode import Opcode

from dexforce_core.errors import RecordingError

MAGIC = b"\x89MCAP0\r\n"
_DATA_OPS = {
    Opcode.HEADER,
    Opcode.SCHEMA,
    Opcode.CHANNEL,
    Opcode.MESSAGE,
    Opcode.CHUNK,
    Opcode.MESSAGE_INDEX,
    Opcode.ATTACHMENT,
    Opcode.METADATA,
}
_SUMMARY_OPS = {
    Opcode.SCHEMA,
    Opcode.CHANNEL,
    Opcode.STATISTICS,
    Opcode.CHUNK_INDEX,
    Opcode.ATTACHMENT_INDEX,
    Opcode.METADATA_INDEX,
    Opcode.SUMMARY_OFFSET,
}
_DATA_END_LEN, _FOOTER_LEN = 4, 20


def check_integrity(data: bytes) -> None:
    """Raise RecordingError unless `data` is a complete MCAP file with valid CRCs."""
    n = len(data)
    if n < 2 * len(MAGIC) or data[: len(MAGIC)] != MAGIC:
        raise RecordingError("not an MCAP file: bad magic at the start")
    if data[-len(MAGIC) :] != MAGIC:
        raise RecordingError(
            "truncated or corrupt: no MCAP magic at the end (unfinished recording?)"
        )
    data_end, footer = _walk(data)
    (data_crc,) = struct.unpack_from("<I", data, data_end + 9)
    if data_crc == 0:
        raise RecordingError("the file has no data-section CRC, so it cannot be checked")
    if zlib.crc32(memoryview(data)[:data_end]) != data_crc:
        raise RecordingError("data-section CRC mismatch: the file is corrupt")
    summary_start, summary_offset_start, summary_crc = struct.unpack_from("<QQI", data, footer + 9)
    if summary_start != data_end + 9 + _DATA_END_LEN:
        raise RecordingError(f"footer points to summary at {summary_start}, not after DataEnd")
    if not summary_start <= summary_offset_start <= footer:
        raise RecordingError("footer's summary offset section lies outside the summary")
    if summary_crc == 0:
        raise RecordingError("the file has no summary CRC, so it cannot be checked")
    if zlib.crc32(memoryview(data)[summary_start : footer + 9 + 16]) != summary_crc:
        raise RecordingError("summary CRC mismatch: the file is corrupt")


def _walk(data: bytes) -> tuple[int, int]:
    """Frame every record; return the offsets of the DataEnd and Footer records."""
    end_of_records = len(data) - len(MAGIC)
    pos, data_end = len(MAGIC), -1
    while pos < end_of_records:
        if pos + 9 > end_of_records:
            raise RecordingError(f"truncated record header at offset {pos}")
        op = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        end = pos + 9 + length
        if end > end_of_records:
            raise RecordingError(f"record at offset {pos} (opcode 0x{op:02x}) runs past the end")
        if pos == len(MAGIC) and op != Opcode.HEADER:
            raise RecordingError("the first record is not an MCAP Header")
        if op == Opcode.FOOTER:
            if length != _FOOTER_LEN or end != end_of_records or data_end < 0:
                raise RecordingError(f"misplaced or malformed Footer at offset {pos}")
            return data_end, pos
        if op == Opcode.DATA_END:
            if data_end >= 0 or length != _DATA_END_LEN:
                raise RecordingError(f"misplaced or malformed DataEnd at offset {pos}")
            data_end = pos
        elif op not in (_DATA_OPS if data_end < 0 else _SUMMARY_OPS):
            where = "data" if data_end < 0 else "summary"
            raise RecordingError(
                f"unexpected record opcode 0x{op:02x} in the {where} section at {pos}"
            )
        elif op == Opcode.HEADER and pos != len(MAGIC):
            raise RecordingError(f"second Header at offset {pos}")
        pos = end
    raise RecordingError("no Footer record: the file is truncated")
