"""MP4 video of wrist images through PyAV, encoded as LeRobot encodes its datasets.

LeRobot's default encoder (`configs/video.py`): libsvtav1, yuv420p, keyframe every 2
frames (g=2), crf 30, preset 12; h264 (libx264, same g and crf) is the fallback for
players without AV1. Frame `i` of the file gets pts `i` in a 1/fps time base, so its
timestamp is exactly i / fps: episodes are appended one after another and an episode's
frames start at `from_timestamp = first frame index / fps`.
"""

from __future__ import annotations

import os
from fractions import Fraction
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from dexforce_core.errors import ConfigError
from dexforce_core.interop.requirements import require
from dexforce_core.kinds import VIDEO_CODECS, VideoCodec
from dexforce_core.validate import choice

PIX_FMT = "yuv420p"
_ENCODERS: dict[str, tuple[str, dict[str, Any]]] = {
    "av1": ("libsvtav1", {"g": 2, "crf": 30, "preset": 12}),
    "h264": ("libx264", {"g": 2, "crf": 30, "preset": None}),
}


def encoder_info(codec: VideoCodec) -> dict[str, Any]:
    """The `video.*` encoder keys LeRobot records in a video feature's info."""
    _, options = _ENCODERS[codec]
    return {
        **{f"video.{k}": v for k, v in options.items()},
        "video.fast_decode": 0,
        "video.extra_options": {},
        "video.video_backend": "pyav",
    }


class VideoWriter:
    """Appends (T, H, W, 3) uint8 images to one MP4 file; a context manager.

    Raises:
        ConfigError: unknown codec, odd image size (yuv420p halves the chroma), or an
            encoder this PyAV build lacks (the message says which codec to use).
    """

    def __init__(self, path: Path, fps: int, height: int, width: int, codec: VideoCodec):
        av = require("av")
        choice("video codec", codec, VIDEO_CODECS)
        if height % 2 or width % 2:
            raise ConfigError(
                f"video needs an even width and height ({PIX_FMT}), got {width}x{height}"
            )
        name, options = _ENCODERS[codec]
        if name not in av.codecs_available:
            other = next(c for c in VIDEO_CODECS if c != codec)
            raise ConfigError(f"this PyAV build has no {name} encoder; use --video-codec {other}")
        os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints its config banner otherwise
        self.path, self.fps, self.frames = path, fps, 0
        self._container = av.open(str(path), mode="w", format="mp4")
        self._stream = self._container.add_stream(name, rate=fps)
        self._stream.width, self._stream.height = width, height
        self._stream.pix_fmt = PIX_FMT
        self._stream.options = {k: str(v) for k, v in options.items() if v is not None}
        self._av = av
        self._shape = (height, width, 3)

    def write(self, images: np.ndarray) -> None:
        """Encode `images` (T, H, W, 3) uint8 as the next T frames."""
        if images.shape[1:] != self._shape or images.dtype != np.uint8:
            raise ConfigError(f"images must be (T, {self._shape}) uint8, got {images.shape}")
        time_base = Fraction(1, self.fps)
        for image in images:
            frame = self._av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")
            frame.pts, frame.time_base = self.frames, time_base
            self._container.mux(self._stream.encode(frame))
            self.frames += 1

    def close(self) -> None:
        """Flush the encoder and finish the file."""
        self._container.mux(self._stream.encode(None))
        self._container.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self._container.close()  # the folder is discarded anyway
