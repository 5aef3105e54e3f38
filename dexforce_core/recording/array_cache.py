"""The arrays attachment: every frame's numbers in binary, so loading a recording is fast.

The topics are the source of truth (Foxglove reads them; salvage rebuilds from them);
decoding ~10^6 JSON numbers costs seconds in Python, so a finished recording also carries
this attachment, written from the same rows, which `RecordingReader.arrays` reads in
milliseconds. `RecordingReader(validate=True)` decodes the topics and rejects a file
whose attachment disagrees with them.

Layout (little-endian): MAGIC, u32 header length, UTF-8 JSON header
`{"arrays": [[key, dtype, shape], ...], "compression": "zstd"}`, then the zstd-compressed
bytes of each array in header order. Only float64 and bool arrays; nothing is pickled.
"""

from __future__ import annotations

import io
import json
import struct
from collections.abc import Callable

import numpy as np
import zstandard

from dexforce_core.errors import RecordingError

ATTACHMENT_NAME = "dexforce/arrays.bin"
MEDIA_TYPE = "application/x-dexforce-arrays"
MAGIC = b"DXARRAYS1\n"
_DTYPES = {"<f8": np.dtype("<f8"), "|b1": np.dtype("|b1")}
_ZSTD_LEVEL = 1  # fast; float trajectories gain little from higher levels


def pack(arrays: dict[str, np.ndarray]) -> bytes:
    """Serialise `arrays` (float64 or bool) into the attachment's bytes."""
    parts, header = [], []
    for key, arr in arrays.items():
        a = np.ascontiguousarray(arr, dtype=bool if arr.dtype == bool else "<f8")
        header.append([key, a.dtype.str, list(a.shape)])
        parts.append(a.tobytes())
    head = json.dumps({"arrays": header, "compression": "zstd"}, separators=(",", ":")).encode()
    body = zstandard.ZstdCompressor(level=_ZSTD_LEVEL).compress(b"".join(parts))
    return b"".join([MAGIC, struct.pack("<I", len(head)), head, body])


def unpack(
    data: bytes, check_shape: Callable[[str, tuple[int, ...]], None]
) -> dict[str, np.ndarray]:
    """Inverse of `pack`: read-only arrays. `check_shape(key, shape)` vets each header
    entry (raising RecordingError) before anything is decompressed."""
    view = memoryview(data)
    if bytes(view[: len(MAGIC)]) != MAGIC or len(view) < len(MAGIC) + 4:
        raise RecordingError(f"attachment {ATTACHMENT_NAME} has no {MAGIC!r} header")
    (head_len,) = struct.unpack_from("<I", view, len(MAGIC))
    body_at = len(MAGIC) + 4 + head_len
    try:
        header = json.loads(bytes(view[len(MAGIC) + 4 : body_at]))
        entries = [
            (str(k), _DTYPES[d], tuple(int(s) for s in shape)) for k, d, shape in header["arrays"]
        ]
    except (ValueError, KeyError, TypeError) as exc:
        raise RecordingError(f"attachment {ATTACHMENT_NAME} has a bad header: {exc!r}") from None
    for key, _, shape in entries:
        check_shape(key, shape)
    sizes = [dtype.itemsize * int(np.prod(shape, dtype=np.int64)) for _, dtype, shape in entries]
    # Read at most what the vetted header allows: a frame's declared size is not trusted.
    with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(view[body_at:])) as stream:
        raw = stream.read(sum(sizes) + 1)
    if len(raw) != sum(sizes):
        raise RecordingError(
            f"attachment {ATTACHMENT_NAME} holds {len(raw)} bytes, header says {sum(sizes)}"
        )
    out, pos = {}, 0
    for (key, dtype, shape), size in zip(entries, sizes, strict=True):
        out[key] = np.frombuffer(
            raw, dtype=dtype, count=size // dtype.itemsize, offset=pos
        ).reshape(shape)
        pos += size
    return out


class ColumnBuffer:
    """Rows of equal keys and shapes appended one at a time; `arrays()` stacks them (T, ...)."""

    def __init__(self) -> None:
        self._columns: dict[str, np.ndarray] = {}
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def append(self, row: dict[str, np.ndarray]) -> None:
        """Append one row (same keys, shapes and dtypes as the first row)."""
        if self._n == 0 and not self._columns:
            self._columns = {k: np.empty((64, *v.shape), dtype=v.dtype) for k, v in row.items()}
        elif self._n == len(next(iter(self._columns.values()))):
            self._columns = {
                k: np.concatenate([c, np.empty_like(c)]) for k, c in self._columns.items()
            }
        n = self._n
        for key, column in self._columns.items():
            column[n] = row[key]
        self._n = n + 1

    def arrays(self) -> dict[str, np.ndarray]:
        """The rows so far, one (T, ...) array per key (copies)."""
        return {k: c[: self._n].copy() for k, c in self._columns.items()}
