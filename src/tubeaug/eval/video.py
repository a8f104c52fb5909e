"""Videos of flown episodes: the onboard camera beside a top view, one video frame per state.

An :class:`EpisodeFrames` holds what a video shows; :func:`episode_frames` builds one from plain
arrays as an episode produces them; :func:`write_episode_video` writes it as H.264 in MP4
(yuv420p, playable in browsers and common players). Each video frame shows, side by side:

* the onboard camera's view at that state (nearest-neighbour upscaled) with the state in numbers;
* the top view (x right, y up, world frame): the walls, the whole reference dashed, the path flown
  so far coloured by speed, the reference point and the vehicle now, the expert's current nominal
  plan with its tube (the band swept by the x-y rectangles x_bar +- z) and the wind arrow;
* an altitude gauge (floor, ceiling, z and the reference z);

with the title and time on top and, on the last frame (held ``hold_s``), the outcome.

Encoding goes through :mod:`tubeaug.media` (PyAV, whose wheel ships FFmpeg with libx264); frames
are drawn with Pillow.
"""

from __future__ import annotations

import numbers
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path

import numpy as np

from tubeaug.errors import require
from tubeaug.eval.video_draw import FrameComposer, video_layout
from tubeaug.eval.video_frames import EpisodeFrames, VideoOptions, episode_frames
from tubeaug.media import VideoFormat, write_video

__all__ = ["EpisodeFrames", "VideoOptions", "compose_frames", "episode_frames", "frame_steps",
           "write_episode_video"]


def frame_steps(frames: EpisodeFrames, fps: float, options: VideoOptions | None = None
                ) -> list[int]:
    """The state index shown by each video frame, held frames included."""
    o = options or VideoOptions()
    t = frames.n_steps
    steps = list(range(0, t + 1, o.stride))
    if steps[-1] != t:
        steps.append(t)
    return steps + [t] * int(round(o.hold_s * fps))


def compose_frames(frames: EpisodeFrames, fps: float = 10, options: VideoOptions | None = None
                   ) -> Iterator[np.ndarray]:
    """The video frames (height, width, 3) uint8 RGB, one per entry of :func:`frame_steps`."""
    composer = FrameComposer(frames, options or VideoOptions())
    last: np.ndarray | None = None
    previous = -1
    for k in frame_steps(frames, fps, options):
        if k != previous or last is None:
            last = composer.frame(k)
            previous = k
        yield last


def _check_fps(fps: float) -> Fraction:
    require(isinstance(fps, numbers.Real) and not isinstance(fps, bool)
            and np.isfinite(float(fps)) and 0 < float(fps) <= 240, "fps",
            f"must be in (0, 240] frames/s, got {fps!r}")
    return Fraction(float(fps)).limit_denominator(1001)


def write_episode_video(frames: EpisodeFrames, path: str | Path, fps: float = 10,
                        options: VideoOptions | None = None) -> Path:
    """Write the episode as an H.264 MP4 video (yuv420p) and return its path.

    One video frame per state (per ``stride`` states), then the last frame held ``hold_s``;
    with ``fps = 1 / dt`` the video plays in real time. The file is written atomically
    (:func:`tubeaug.media.write_video`), so ``path`` is never half written.

    Args:
        frames: what to show.
        path: target file; its suffix must be ``.mp4``. Parent folders are created.
        fps: frames per second of the video.
        options: look and encoding (default :class:`VideoOptions`).

    Raises:
        ConfigError: for bad inputs or options, before anything is written.
    """
    require(isinstance(frames, EpisodeFrames), "frames",
            f"must be an EpisodeFrames, got {type(frames).__name__}")
    path = Path(path)
    require(path.suffix.lower() == ".mp4", "path", f"must end in .mp4, got {str(path)!r}")
    rate = _check_fps(fps)
    options = options or VideoOptions()
    layout = video_layout(frames, options)
    fmt = VideoFormat(fps=rate, pix_fmt="yuv420p",
                      options={"crf": str(options.crf), "preset": options.preset},
                      threads=options.threads, faststart=True, title=frames.title)
    return write_video(path, compose_frames(frames, float(rate), options), layout.width,
                       layout.height, fmt)
