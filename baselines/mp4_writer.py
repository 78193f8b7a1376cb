"""MP4 files that browsers and GitHub play: H.264 through imageio-ffmpeg's bundled ffmpeg.

OpenCV's wheels write MPEG-4 Part 2 (``mp4v``) only, which browsers do not play. The
``imageio-ffmpeg`` wheel (the ``video`` extra, also in ``dev``) ships an ffmpeg binary with
libx264, so :class:`Mp4Writer` pipes the frames to it and writes H.264 in yuv420p (the
pixel format every player decodes). Without that package it falls back to OpenCV's
``mp4v`` and warns once, naming the extra to install.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import cv2
import numpy as np

H264 = "h264"
MPEG4_PART2 = "mp4v"
VIDEO_EXTRA_HINT = ("pip install 'uav-land-bench[video]' (imageio-ffmpeg) for H.264 MP4s "
                    "that browsers play")


def h264_available() -> bool:
    """Whether imageio-ffmpeg (and its bundled ffmpeg) is installed."""
    try:
        import imageio_ffmpeg

        imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        return False
    return True


class Mp4Writer:
    """Writes BGR ``uint8`` frames of one size to ``path`` (H.264 when it can).

    ``codec`` is :data:`H264` or :data:`MPEG4_PART2`, the one actually used. Use as a
    context manager, or call :meth:`close`; frame sizes must be even (yuv420p).
    """

    def __init__(self, path: str | Path, size_px: tuple[int, int], fps: float) -> None:
        self.path = Path(path)
        width, height = size_px
        if width % 2 or height % 2:
            raise ValueError(f"MP4 frame size must be even (yuv420p), got {width}x{height}")
        self.size_px = (int(width), int(height))
        self._generator: Any = None
        self._cv_writer: cv2.VideoWriter | None = None
        if h264_available():
            import imageio_ffmpeg

            # macro_block_size 2: keep the size as it is (the default 16 would rescale).
            self._generator = imageio_ffmpeg.write_frames(
                str(self.path), self.size_px, pix_fmt_in="bgr24", pix_fmt_out="yuv420p",
                fps=float(fps), codec="libx264", macro_block_size=2,
                output_params=["-movflags", "+faststart"], ffmpeg_log_level="error")
            self._generator.send(None)  # start ffmpeg
            self.codec = H264
        else:
            warnings.warn(f"writing MPEG-4 Part 2 ('mp4v'), which browsers do not play: "
                          f"{VIDEO_EXTRA_HINT}", stacklevel=2)
            self._cv_writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"),
                                              float(fps), self.size_px)
            if not self._cv_writer.isOpened():
                raise RuntimeError(
                    f"OpenCV could not open an 'mp4v' video writer for {str(self.path)!r} "
                    f"({width}x{height} at {fps} fps): check that the folder is writable, "
                    f"or {VIDEO_EXTRA_HINT}")
            self.codec = MPEG4_PART2

    def write(self, frame: np.ndarray) -> None:
        """Append one frame (``(height, width, 3)`` BGR ``uint8``)."""
        if frame.shape != (self.size_px[1], self.size_px[0], 3) or frame.dtype != np.uint8:
            raise ValueError(f"frame must be {self.size_px[1]}x{self.size_px[0]}x3 uint8, got "
                             f"{frame.shape} {frame.dtype}")
        if self._generator is not None:
            self._generator.send(np.ascontiguousarray(frame))
        else:
            self._cv_writer.write(frame)

    def close(self) -> None:
        """Finish the file (flushes ffmpeg); safe to call twice."""
        if self._generator is not None:
            self._generator.close()
            self._generator = None
        if self._cv_writer is not None:
            self._cv_writer.release()
            self._cv_writer = None

    def __enter__(self) -> Mp4Writer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
