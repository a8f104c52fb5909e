"""Pictures for people: single views and contact sheets of views along the reference.

These back the ``tubeaug render`` command: ``render_single`` writes what the camera sees from one
state, ``render_along_reference`` + ``contact_sheet`` what it sees along the figure-eight (like
the right half of the paper's Fig. 2).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tubeaug.errors import require
from tubeaug.trajectories.base import Trajectory
from tubeaug.trajectories.lemniscate import Lemniscate
from tubeaug.vision.camera import CameraConfig
from tubeaug.vision.renderer import Renderer
from tubeaug.vision.world import World, WorldConfig

if TYPE_CHECKING:
    from PIL.Image import Image as PILImage


def _open(world: World | WorldConfig | Renderer | None, camera: CameraConfig | None
          ) -> tuple[Renderer, bool]:
    """A renderer for ``world`` (reused when one is given) and whether to close it after."""
    if isinstance(world, Renderer):
        return world, False
    return Renderer(world, camera, max_batch=256), True


def save_png(image: np.ndarray | PILImage, path: str | Path) -> Path:
    """Write a (H, W) uint8 image (or a PIL image) as PNG, creating parent folders."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    img = image if isinstance(image, Image.Image) else Image.fromarray(np.asarray(image))
    img.save(path, format="PNG")
    return path


def render_single(world: World | WorldConfig | Renderer | None, state: Sequence[float],
                  camera: CameraConfig | None = None, out: str | Path | None = None
                  ) -> np.ndarray:
    """The camera image (H, W) uint8 seen from one linear state [p, v, roll, pitch] (8).

    Args:
        world: the world (or a WorldConfig, or an open Renderer to reuse).
        state: x (8) in the world frame: position [m], velocity [m/s], roll, pitch [rad].
        camera: the camera (default CameraConfig()).
        out: if given, the image is also written there as PNG.
    """
    x = np.asarray(state, dtype=float)
    require(x.shape == (8,), "state", f"must have 8 values [x, y, z, vx, vy, vz, roll, pitch], "
                                      f"got shape {x.shape}")
    require(bool(np.all(np.isfinite(x))), "state", "must be finite")
    renderer, owned = _open(world, camera)
    try:
        image = renderer.render_states(x[None])[0]
    finally:
        if owned:
            renderer.close()
    if out is not None:
        save_png(image, out)
    return image


def reference_states(traj: Trajectory | None = None, n: int = 24, t0: float | None = None,
                     t1: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """n reference states (n, 8) and their times (n,) [s], evenly spaced along one lap.

    Defaults: the paper's figure-eight, from the end of its start ramp over one lap.
    """
    require(n > 0, "n", f"must be a positive number of views, got {n}")
    traj = traj if traj is not None else Lemniscate()
    if t0 is None:
        t0 = float(getattr(traj, "ramp", 0.0))
    if t1 is None:
        omega = getattr(traj, "omega", None)
        t1 = t0 + (2 * np.pi / omega if omega else float(traj.duration) - t0)
    times = np.linspace(t0, t1, n, endpoint=False)
    return traj.states(times), times


def render_along_reference(world: World | WorldConfig | Renderer | None = None,
                           traj: Trajectory | None = None, n: int = 24,
                           camera: CameraConfig | None = None
                           ) -> tuple[np.ndarray, list[str]]:
    """Views (n, H, W) uint8 along a reference and a label per view (time and position).

    Args:
        world: the world (or a WorldConfig, or an open Renderer to reuse).
        traj: a Trajectory (default: the paper's figure-eight, one lap after the ramp).
        n: number of views.
        camera: the camera (default CameraConfig()).
    """
    states, times = reference_states(traj, n)
    renderer, owned = _open(world, camera)
    try:
        images = renderer.render_states(states)
    finally:
        if owned:
            renderer.close()
    labels = [f"t {t:4.1f} s  ({s[0]:+.1f}, {s[1]:+.1f}) m"
              for t, s in zip(times, states, strict=True)]
    return images, labels


def contact_sheet(images: np.ndarray, labels: Sequence[str] | None = None, cols: int = 6,
                  scale: int = 3, pad: int = 4) -> PILImage:
    """A grid of images (B, H, W) uint8 as one PIL image, each enlarged ``scale`` times.

    Labels, when given, are written under each image. The background is mid-grey so that white
    (no surface) stays visible.
    """
    from PIL import Image, ImageDraw, ImageFont

    images = np.asarray(images)
    require(images.ndim == 3 and len(images) > 0, "images",
            f"must have shape (B, H, W) with B > 0, got {images.shape}")
    require(labels is None or len(labels) == len(images), "labels",
            "must have one label per image")
    require(cols > 0 and scale > 0 and pad >= 0, "contact_sheet", "cols, scale > 0, pad >= 0")
    b, h, w = images.shape
    cols = min(cols, b)
    rows = -(-b // cols)
    th = 12 if labels is not None else 0
    cw, ch = w * scale + pad, h * scale + th + pad
    sheet = Image.new("L", (cols * cw + pad, rows * ch + pad), 128)
    draw = ImageDraw.Draw(sheet)
    try:
        font = ImageFont.load_default(size=10)
    except (TypeError, OSError):  # Pillow < 10.1 or no FreeType: the bitmap font
        font = ImageFont.load_default()
    for i, img in enumerate(images):
        x, y = pad + (i % cols) * cw, pad + (i // cols) * ch
        tile = Image.fromarray(img).resize((w * scale, h * scale), Image.Resampling.NEAREST)
        sheet.paste(tile, (x, y))
        if labels is not None:
            draw.text((x, y + h * scale), labels[i], fill=0, font=font)
    return sheet


def along_reference_sheet(out: str | Path, world: World | WorldConfig | None = None,
                          n: int = 24, camera: CameraConfig | None = None, cols: int = 6,
                          traj: Trajectory | None = None) -> Path:
    """Render views along a reference (default: the figure-eight) and write their contact sheet
    to ``out`` (PNG)."""
    images, labels = render_along_reference(world, traj=traj, n=n, camera=camera)
    return save_png(contact_sheet(images, labels, cols=cols), out)
