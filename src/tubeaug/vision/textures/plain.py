"""Texture-poor grayscale surfaces: a striped sports pitch, a plain concrete floor with sparse
markers, plain painted walls.

Real rooms are rarely photo mosaics (:mod:`tubeaug.vision.textures.mosaic`). These textures are
built to be hard for structure from motion and for a policy that reads its position from images:

* :func:`pitch`: mowing stripes (alternating bands of ``stripe_m`` across x, a few grey levels
  apart), fine low-contrast grass noise and white lines (a boundary ``line_inset_m`` inside the
  edges, a half-way line at the surface's centre, a centre circle). Periodic along x, constant
  along y between the lines, symmetric under a half turn: a small view is ambiguous.
* :func:`concrete`: one grey level, a smooth low-contrast brightness field (a few grey levels
  over ~0.5 m), fine grain, and ``markers`` dark tape crosses at random places: the only
  distinctive features, most views show none.
* :func:`carpet`: office carpet tiles laid quarter-turned (a faint checkerboard of tiles a few
  grey levels apart), dark seams between them and a coarse pile grain: periodic in both x and
  y, no markings at all. Kept out of every design choice: the world "like them that the
  project has not seen" (issue 28).
* :func:`paint`: a plain wall or ceiling, one grey level with a very smooth, faint shading.

All are deterministic functions of the generator's state and stay within [8, 240] (pure white
is kept for "no surface", :mod:`tubeaug.vision.textures.unseen`). Lengths are metres on the
surface; ``texels_per_m`` sets the resolution; row 0 is the top of the image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from tubeaug.errors import require
from tubeaug.vision.textures.mosaic import smooth_field


@dataclass(frozen=True)
class PitchLook:
    """A striped pitch's layout and grey levels.

    Attributes:
        stripe_m: width of one mowing stripe [m] (two stripes make one period along x).
        stripe_grey: grey levels of the light and dark stripes (0..255).
        grain_std: standard deviation of the fine grass noise [grey levels].
        line_m: width of the white lines [m].
        line_grey: grey level of the lines.
        line_inset_m: the boundary line's distance inside the surface's edges [m].
        circle_m: radius of the centre circle [m].
    """

    stripe_m: float = 1.0
    stripe_grey: tuple[float, float] = (118.0, 132.0)
    grain_std: float = 4.0
    line_m: float = 0.08
    line_grey: float = 225.0
    line_inset_m: float = 0.5
    circle_m: float = 1.5

    def __post_init__(self) -> None:
        require(self.stripe_m > 0 and self.line_m > 0 and self.circle_m > 0, "world.pitch",
                "stripe, line and circle sizes must be positive [m]")


@dataclass(frozen=True)
class ConcreteLook:
    """A plain concrete floor's grey levels and markers.

    Attributes:
        grey: mean grey level.
        shading_std: standard deviation of the smooth brightness field [grey levels].
        shading_m: its correlation length [m].
        grain_std: standard deviation of the fine grain [grey levels].
        markers: number of dark tape crosses.
        marker_m: arm length of a cross [m]; marker_width_m: tape width [m].
        marker_grey: grey level of the tape.
    """

    grey: float = 140.0
    shading_std: float = 3.0
    shading_m: float = 0.5
    grain_std: float = 2.5
    markers: int = 8
    marker_m: float = 0.3
    marker_width_m: float = 0.05
    marker_grey: float = 45.0

    def __post_init__(self) -> None:
        require(self.markers >= 0, "world.concrete.markers", "must be >= 0")
        require(self.marker_m > 0 and self.marker_width_m > 0 and self.shading_m > 0,
                "world.concrete", "marker and shading sizes must be positive [m]")


@dataclass(frozen=True)
class CarpetLook:
    """Carpet tiles' layout and grey levels.

    Attributes:
        tile_m: side of one square tile [m].
        tile_grey: grey levels of the two pile directions (quarter-turned neighbours).
        seam_m: width of the seams between tiles [m]; seam_grey: their grey level.
        grain_std: standard deviation of the pile grain [grey levels].
        grain_m: the grain's correlation length [m] (loop pile: a few millimetres to a
            centimetre).
    """

    tile_m: float = 0.5
    tile_grey: tuple[float, float] = (92.0, 100.0)
    seam_m: float = 0.01
    seam_grey: float = 78.0
    grain_std: float = 7.0
    grain_m: float = 0.012

    def __post_init__(self) -> None:
        require(self.tile_m > 0 and 0 < self.seam_m < self.tile_m and self.grain_m > 0,
                "world.carpet", "tile, seam and grain sizes must be positive [m], the seam "
                                "narrower than a tile")


def _finish(canvas: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(canvas), 8, 240).astype(np.uint8)


def _grain(shape: tuple[int, int], std: float, rng: np.random.Generator,
           sigma_texels: float = 0.7) -> np.ndarray:
    """Noise of standard deviation ``std``, correlated over ``sigma_texels`` (default: about one
    texel, fine)."""
    g = ndimage.gaussian_filter(rng.standard_normal(shape), sigma_texels)
    return std * g / (g.std() + 1e-12)


def pitch(shape: tuple[int, int], texels_per_m: float, rng: np.random.Generator,
          look: PitchLook = PitchLook()) -> np.ndarray:
    """A striped pitch (H, W) uint8: stripes across the rows' direction (x), white lines."""
    h, w = shape
    require(h > 0 and w > 0, "world.texture", f"texture shape must be positive, got {shape}")
    x = (np.arange(w) + 0.5) / texels_per_m  # [m] from the left edge
    y = (h - np.arange(h) - 0.5) / texels_per_m  # [m] from the bottom edge
    band = (np.floor(x / look.stripe_m).astype(int) % 2).astype(float)
    lo, hi = look.stripe_grey
    canvas = np.broadcast_to(lo + (hi - lo) * band, (h, w)) + _grain(shape, look.grain_std, rng)
    length, width = w / texels_per_m, h / texels_per_m
    xx, yy = np.meshgrid(x, y)
    half = look.line_m / 2
    inset = look.line_inset_m
    boundary = (((np.abs(xx - inset) < half) | (np.abs(xx - (length - inset)) < half))
                & (yy > inset - half) & (yy < width - inset + half)) | \
               (((np.abs(yy - inset) < half) | (np.abs(yy - (width - inset)) < half))
                & (xx > inset - half) & (xx < length - inset + half))
    halfway = (np.abs(xx - length / 2) < half) & (yy > inset) & (yy < width - inset)
    circle = np.abs(np.hypot(xx - length / 2, yy - width / 2) - look.circle_m) < half
    lines = boundary | halfway | circle
    canvas = np.where(lines, look.line_grey + _grain(shape, look.grain_std, rng), canvas)
    return _finish(canvas)


def concrete(shape: tuple[int, int], texels_per_m: float, rng: np.random.Generator,
             look: ConcreteLook = ConcreteLook()) -> np.ndarray:
    """A plain concrete floor (H, W) uint8 with ``look.markers`` dark tape crosses."""
    h, w = shape
    require(h > 0 and w > 0, "world.texture", f"texture shape must be positive, got {shape}")
    canvas = (look.grey + look.shading_std * smooth_field(shape, look.shading_m * texels_per_m,
                                                         rng)
              + _grain(shape, look.grain_std, rng))
    arm = look.marker_m * texels_per_m
    tape = look.marker_width_m * texels_per_m / 2
    rows, cols = np.mgrid[0:h, 0:w]
    for _ in range(look.markers):
        r0, c0 = rng.uniform(arm, h - arm), rng.uniform(arm, w - arm)
        angle = rng.uniform(0.0, np.pi / 2)
        c, s = np.cos(angle), np.sin(angle)
        dr, dc = rows - r0, cols - c0
        along, across = c * dc + s * dr, -s * dc + c * dr
        cross = ((np.abs(along) < arm) & (np.abs(across) < tape)) | \
                ((np.abs(across) < arm) & (np.abs(along) < tape))
        canvas[cross] = look.marker_grey + _grain(shape, 2.0, rng)[cross]
    return _finish(canvas)


def carpet(shape: tuple[int, int], texels_per_m: float, rng: np.random.Generator,
           look: CarpetLook = CarpetLook()) -> np.ndarray:
    """Carpet tiles (H, W) uint8: a faint checkerboard of ``look.tile_m`` tiles, seams."""
    h, w = shape
    require(h > 0 and w > 0, "world.texture", f"texture shape must be positive, got {shape}")
    x = (np.arange(w) + 0.5) / texels_per_m
    y = (h - np.arange(h) - 0.5) / texels_per_m
    xx, yy = np.meshgrid(x, y)
    ix, iy = np.floor(xx / look.tile_m), np.floor(yy / look.tile_m)
    lo, hi = look.tile_grey
    canvas = lo + (hi - lo) * ((ix + iy) % 2)
    canvas = canvas + _grain(shape, look.grain_std, rng, look.grain_m * texels_per_m)
    half = look.seam_m / 2
    seam = (np.abs(xx - look.tile_m * np.round(xx / look.tile_m)) < half) | \
           (np.abs(yy - look.tile_m * np.round(yy / look.tile_m)) < half)
    canvas[seam] = look.seam_grey + _grain(shape, 2.0, rng)[seam]
    return _finish(canvas)


def paint(shape: tuple[int, int], texels_per_m: float, rng: np.random.Generator,
          grey: float = 175.0, shading_std: float = 2.0) -> np.ndarray:
    """A plain painted surface (H, W) uint8: one grey level, a faint shading over ~2 m."""
    h, w = shape
    require(h > 0 and w > 0, "world.texture", f"texture shape must be positive, got {shape}")
    return _finish(grey + shading_std * smooth_field(shape, 2.0 * texels_per_m, rng)
                   + _grain(shape, 1.0, rng))
