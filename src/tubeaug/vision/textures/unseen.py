"""Pixels without a surface: the renderer's clear colour, and a random texture to put there.

A mesh (a reconstruction) has no surface where no demonstration frame looked; its renders are
white (255) there. Left white, such pixels teach a policy that seeing more white floor means
flying lower (docs/results.md); :func:`fill_unseen` puts a smooth random field there instead.
Through a real camera the fill must come first, on the render (the sensor turns 255 into
other grey levels and saturates bright surfaces to 255).
"""

from __future__ import annotations

import numpy as np

UNSEEN = 255  # the renderer's clear colour: no surface in that direction


def fill_unseen(images: np.ndarray, rng: np.random.Generator, cells: int = 8) -> np.ndarray:
    """``images`` (B, 1, H, W) or (B, H, W) uint8 with their white pixels (no surface) replaced,
    per image, by
    a smooth random field: a ``cells`` x ``cells`` grid of uniform values upsampled bilinearly,
    of random mean (40..220 grey levels) and contrast (standard deviation 5..60).

    Textured surfaces of the worlds used here never render pure white (the default room's
    brightest texel renders 241), so 255 marks exactly the pixels without a surface.
    """
    if images.ndim == 3:
        return fill_unseen(images[:, None], rng, cells)[:, 0]
    out = images.copy()
    mask = out == UNSEEN
    rows = np.flatnonzero(mask.reshape(len(out), -1).any(axis=1))
    if rows.size == 0:
        return out
    h, w = out.shape[-2:]
    grid = rng.random((rows.size, cells, cells))
    yi = np.linspace(0, cells - 1, h)
    xi = np.linspace(0, cells - 1, w)
    y0 = np.minimum(yi.astype(int), cells - 2)
    x0 = np.minimum(xi.astype(int), cells - 2)
    fy, fx = (yi - y0)[:, None], (xi - x0)[None, :]
    g = grid[:, y0][:, :, x0] * (1 - fy) * (1 - fx) + grid[:, y0 + 1][:, :, x0] * fy * (1 - fx) \
        + grid[:, y0][:, :, x0 + 1] * (1 - fy) * fx + grid[:, y0 + 1][:, :, x0 + 1] * fy * fx
    g = (g - g.mean(axis=(1, 2), keepdims=True)) / (g.std(axis=(1, 2), keepdims=True) + 1e-6)
    mean = rng.uniform(40.0, 220.0, (rows.size, 1, 1))
    contrast = rng.uniform(5.0, 60.0, (rows.size, 1, 1))
    field = np.clip(np.rint(mean + contrast * g), 0, UNSEEN - 1).astype(np.uint8)
    for k, r in enumerate(rows):
        m = mask[r, 0]
        out[r, 0][m] = field[k][m]
    return out
