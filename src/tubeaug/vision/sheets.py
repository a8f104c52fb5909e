"""Pictures for people: single views and contact sheets of views from plain states.

These back the ``tubeaug render`` command: :func:`render_single` writes what the camera sees from
one state, :func:`render_views` + :func:`contact_sheet` what it sees from many (the views along a
reference, like the right half of the paper's Fig. 2, are chosen in
:mod:`tubeaug.experiments.sheets`). PNG files are written atomically
(:func:`tubeaug.io.atomic_path`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tubeaug.errors import require
from tubeaug.io import atomic_path
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.world import World, WorldConfig

if TYPE_CHECKING:
    from PIL.Image import Image as PILImage


def save_png(image: np.ndarray | PILImage, path: str | Path) -> Path:
    """Write a (H, W) uint8 image (or a PIL image) as PNG, atomically, creating parent folders."""
    from PIL import Image

    path = Path(path)
    img = image if isinstance(image, Image.Image) else Image.fromarray(np.asarray(image))
    with atomic_path(path) as tmp:
        img.save(tmp, format="PNG")
    return path


def render_views(world: World | WorldConfig | Renderer | None, states: np.ndarray,
                 camera: CameraConfig | None = None) -> np.ndarray:
    """The camera images (B, H, W) uint8 seen from linear states (B, 8) [p, v, roll, pitch].

    Args:
        world: the world (or a WorldConfig, or an open Renderer to reuse; None: the default
            room).
        states: x (B, 8) in the world frame: position [m], velocity [m/s], roll, pitch [rad].
        camera: the camera of a renderer opened here (default CameraConfig()).
    """
    if isinstance(world, Renderer):
        return world.render_states(states)
    with Renderer(world, camera, max_batch=256) as renderer:
        return renderer.render_states(states)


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
    image = render_views(world, x[None], camera)[0]
    if out is not None:
        save_png(image, out)
    return image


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
