"""`BodyDecoder`: an upload body, streamed chunk by chunk into a file.

Two encodings: a raw body (any content type but multipart, e.g.
`application/octet-stream`) is the file itself; `multipart/form-data` carries it in the
part named `file`, and small text parts named in `fields` (at most `MAX_FIELD_BYTES`
each, e.g. an import's `map`) are kept in `BodyDecoder.fields`; other parts are ignored.
Multipart is parsed incrementally with python-multipart, so no copy of the upload is
ever held in memory or spooled outside the data dir.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import BinaryIO

from python_multipart.exceptions import MultipartParseError
from python_multipart.multipart import MultipartParser, parse_options_header

from dexforce_core.errors import ConfigError

FILE_FIELD = b"file"
MAX_FIELD_BYTES = 64 * 1024


@dataclass
class _Part:
    """Headers of the multipart part being parsed."""

    header_name: bytes = b""
    header_value: bytes = b""
    headers: dict[bytes, bytes] = field(default_factory=dict)
    active: bool = False
    field_name: str | None = None


class BodyDecoder:
    """Feeds body chunks of one request into `out`; see the module docstring."""

    def __init__(
        self, content_type: str | None, out: BinaryIO, fields: tuple[str, ...] = ()
    ) -> None:
        self.out = out
        self.filename: str | None = None
        self.bytes_written = 0
        self.fields: dict[str, str] = {}
        self._wanted = fields
        self._field_data: dict[str, bytearray] = {}
        mime, options = parse_options_header(content_type or "application/octet-stream")
        self._parser: MultipartParser | None = None
        if mime == b"multipart/form-data":
            boundary = options.get(b"boundary")
            if not boundary:
                raise ConfigError("multipart/form-data body without a boundary")
            self._parser = self._multipart(boundary)
        self._found = self._parser is None  # a raw body is the file

    def feed(self, chunk: bytes) -> None:
        if self._parser is None:
            self._write(chunk)
            return
        try:
            self._parser.write(chunk)
        except MultipartParseError as exc:
            raise ConfigError(f"malformed multipart body: {exc}") from None

    def finish(self) -> None:
        """End of body; ConfigError if a multipart body had no `file` part."""
        if self._parser is not None:
            try:
                self._parser.finalize()
            except MultipartParseError as exc:
                raise ConfigError(f"malformed multipart body: {exc}") from None
        if not self._found:
            raise ConfigError("multipart upload has no part named 'file'")
        for name, data in self._field_data.items():
            try:
                self.fields[name] = data.decode("utf-8")
            except UnicodeDecodeError:
                raise ConfigError(f"multipart part {name!r} is not UTF-8 text") from None

    def _write(self, data: bytes) -> None:
        self.out.write(data)
        self.bytes_written += len(data)

    def _multipart(self, boundary: bytes) -> MultipartParser:
        part = _Part()

        def on_part_begin() -> None:
            part.headers = {}

        def on_header_field(data: bytes, start: int, end: int) -> None:
            part.header_name += data[start:end]

        def on_header_value(data: bytes, start: int, end: int) -> None:
            part.header_value += data[start:end]

        def on_header_end() -> None:
            part.headers[part.header_name.lower()] = part.header_value
            part.header_name, part.header_value = b"", b""

        def on_headers_finished() -> None:
            _, opts = parse_options_header(part.headers.get(b"content-disposition", b""))
            name = opts.get(b"name", b"").decode("utf-8", "replace")
            part.active = not self._found and name == FILE_FIELD.decode()
            part.field_name = name if name in self._wanted else None
            if part.field_name is not None:
                self._field_data[name] = bytearray()
            if part.active:
                self._found = True
                filename = opts.get(b"filename")
                self.filename = filename.decode("utf-8", "replace") if filename else None

        def on_part_data(data: bytes, start: int, end: int) -> None:
            if part.active:
                self._write(data[start:end])
            elif part.field_name is not None:
                buf = self._field_data[part.field_name]
                buf += data[start:end]
                if len(buf) > MAX_FIELD_BYTES:
                    raise ConfigError(
                        f"multipart part {part.field_name!r} exceeds {MAX_FIELD_BYTES} bytes"
                    )

        def on_part_end() -> None:
            part.active = False
            part.field_name = None

        callbacks = {
            "on_part_begin": on_part_begin,
            "on_header_field": on_header_field,
            "on_header_value": on_header_value,
            "on_header_end": on_header_end,
            "on_headers_finished": on_headers_finished,
            "on_part_data": on_part_data,
            "on_part_end": on_part_end,
        }
        return MultipartParser(boundary, callbacks)  # type: ignore[arg-type]
