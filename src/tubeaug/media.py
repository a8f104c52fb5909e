"""The one video encoder of the project: H.264 in MP4 through PyAV (whose wheel ships FFmpeg with
libx264).

:class:`VideoFormat` says how to encode (frame rate, pixel format, x264 options, threads,
container flags), :class:`VideoWriter` encodes frames one at a time into a file and
:func:`write_video` writes a whole sequence of frames atomically (:func:`tubeaug.io.atomic_path`).
Frames are uint8 arrays, either grey (H, W) or RGB (H, W, 3); each frame gets the next
presentation time, ``index / fps`` seconds.

Used by the episode videos (:mod:`tubeaug.eval.video`: RGB, yuv420p, crf and preset) and by the
LeRobot export's video stream (:mod:`tubeaug.export.lerobot`: grey, yuv420p as LeRobot writes it
or full-range yuvj444p, with qp 0 for lossless coding or a crf).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.io import atomic_path

PIX_FMTS = ("yuv420p", "yuvj420p", "yuvj444p")
INSTALL_HINT = ("PyAV is a dependency of tubeaug; reinstall it "
                "(pip install 'av>=12,<19' or pip install -e .)")


@dataclass(frozen=True)
class VideoFormat:
    """How a video is encoded.

    Attributes:
        fps: frames per second (positive; a Fraction for rates such as 30000/1001).
        pix_fmt: "yuv420p" (limited range, what browsers and players expect), "yuvj420p" or
            "yuvj444p" (full range; 4:4:4 with ``{"qp": "0"}`` is lossless for grey frames).
        options: libx264 options by name, e.g. ``{"crf": "20", "preset": "veryfast"}``,
            ``{"qp": "0"}`` (lossless) or ``{"crf": "30", "g": "2"}`` (a key frame every 2).
        threads: encoder threads (0: as many as the encoder likes); None: FFmpeg's default.
        faststart: put the index at the front of the file (a browser starts playing before the
            download ends).
        title: the container's title metadata ("" for none).
    """

    fps: Fraction | int
    pix_fmt: str = "yuv420p"
    options: dict[str, str] = field(default_factory=dict)
    threads: int | None = None
    faststart: bool = False
    title: str = ""

    def __post_init__(self) -> None:
        require(Fraction(self.fps) > 0, "video.fps", f"must be positive, got {self.fps!r}")
        require(self.pix_fmt in PIX_FMTS, "video.pix_fmt",
                f"must be one of {', '.join(PIX_FMTS)}, got {self.pix_fmt!r}")
        require(self.threads is None or self.threads >= 0, "video.threads",
                f"must be >= 0 or None, got {self.threads!r}")

    @property
    def time_base(self) -> Fraction:
        """Seconds per frame, the time unit of the stream."""
        return 1 / Fraction(self.fps)


def _av() -> Any:
    try:
        import av
    except ImportError as err:  # pragma: no cover - depends on the installation
        raise ConfigError("video", f"writing videos needs PyAV: {INSTALL_HINT}") from err
    return av


class VideoWriter:
    """An H.264 MP4 file being written, one frame at a time; a context manager that closes it.

    Args:
        path: the file to write (the MP4 container is chosen explicitly, so any name works;
            parent folders are created).
        width, height: frame size in pixels (even for the 4:2:0 formats).
        fmt: the encoding.

    Attributes:
        path: the file.
        frames: frames encoded so far.
    """

    def __init__(self, path: str | Path, width: int, height: int, fmt: VideoFormat) -> None:
        require(width > 0 and height > 0, "video.size",
                f"must be positive, got {width} x {height}")
        av = _av()
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.frames = 0
        self._av, self._fmt = av, fmt
        self._size = (height, width)
        options = {"movflags": "+faststart"} if fmt.faststart else {}
        self._container = av.open(str(self.path), mode="w", format="mp4", options=options)
        if fmt.title:
            self._container.metadata["title"] = fmt.title
        stream = self._container.add_stream("libx264", rate=fmt.fps, options=dict(fmt.options))
        stream.width, stream.height = width, height
        stream.pix_fmt = fmt.pix_fmt
        stream.time_base = fmt.time_base
        stream.codec_context.time_base = fmt.time_base
        if fmt.threads is not None:
            stream.codec_context.thread_count = fmt.threads
        self._stream = stream

    def add(self, frame: np.ndarray) -> None:
        """Encode one uint8 frame: grey (H, W) or RGB (H, W, 3) of the writer's size."""
        require(frame.dtype == np.uint8 and frame.shape[:2] == self._size
                and frame.ndim in (2, 3) and (frame.ndim == 2 or frame.shape[2] == 3),
                "video.frame", f"must be uint8 (H, W) or (H, W, 3) with (H, W) = {self._size}, "
                               f"got {frame.dtype} {frame.shape}")
        pixels = "gray" if frame.ndim == 2 else "rgb24"
        video_frame = self._av.VideoFrame.from_ndarray(np.ascontiguousarray(frame),
                                                       format=pixels)
        video_frame.pts = self.frames
        video_frame.time_base = self._fmt.time_base
        self._container.mux(self._stream.encode(video_frame))
        self.frames += 1

    def close(self) -> None:
        """Flush the encoder and close the file."""
        self._container.mux(self._stream.encode(None))
        self._container.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        if kind is None:
            self.close()
        else:  # the file is abandoned: close without flushing what is buffered
            with contextlib.suppress(Exception):
                self._container.close()


def write_video(path: str | Path, frames: Iterable[np.ndarray], width: int, height: int,
                fmt: VideoFormat) -> Path:
    """Encode ``frames`` (uint8 (H, W) grey or (H, W, 3) RGB) into the MP4 file ``path``,
    atomically: ``path`` is the old file or the complete new one, never half of one."""
    with atomic_path(path) as tmp, VideoWriter(tmp, width, height, fmt) as writer:
        for frame in frames:
            writer.add(frame)
    return Path(path)

