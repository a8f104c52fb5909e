"""The procedural room: floor, four walls and a ceiling. The default (``style="mosaic"``) is
textured with locally unique photo mosaics (:mod:`tubeaug.vision.textures.mosaic`), so that
position is observable from one view; the texture-poor styles (``"pitch"``, ``"concrete"``,
``"carpet"``: :mod:`tubeaug.vision.textures.plain`) have the same geometry and placement, a
striped pitch, a plain concrete floor with a few markers or carpet tiles under plain painted
walls and ceiling."""

from __future__ import annotations

import numpy as np

from tubeaug.vision.textures.mosaic import mosaic
from tubeaug.vision.textures.plain import carpet, concrete, paint, pitch
from tubeaug.vision.worlds.world import World, WorldConfig, concatenate, textured_quad


def default_room(cfg: WorldConfig | None = None) -> World:
    """The procedural room: floor, four walls and ceiling (12 triangles), mosaic-textured.

    Floor z = 0 over [-L/2, L/2] x [-W/2, W/2], ceiling at z = H, with (L, W, H) =
    ``cfg.room_size``. The floor texture has ``cfg.texels_per_m`` texels per metre and is locally
    unique (see :mod:`tubeaug.vision.textures.mosaic`); walls and ceiling use half that resolution.
    Each surface's texture is seeded from ``cfg.seed`` and the surface index, so changing one
    surface's size leaves the others unchanged.
    """
    cfg = cfg if cfg is not None else WorldConfig()
    length, width, height = (float(s) for s in cfg.room_size)
    x0, y0 = -length / 2, -width / 2
    ex, ey, ez = np.eye(3, dtype=np.float32) * np.array([length, width, height], np.float32)
    o = np.array([x0, y0, 0.0], np.float32)
    # (origin, edge_u, edge_v, surface extent [m] along u and v, texels per metre)
    tpm = cfg.texels_per_m
    surfaces = [  # each seen from inside the room without mirroring
        (o, ex, ey, length, width, tpm),  # floor, seen from above: +x right, +y up the image
        (o + ex + ez, -ex, ey, length, width, tpm / 2),  # ceiling
        (o + ex, -ex, ez, length, height, tpm / 2),  # wall y = -W/2
        (o + ey, ex, ez, length, height, tpm / 2),  # wall y = +W/2
        (o, ey, ez, width, height, tpm / 2),  # wall x = -L/2
        (o + ex + ey, -ey, ez, width, height, tpm / 2),  # wall x = +L/2
    ]
    parts = []
    for k, (origin, eu, ev, su, sv, t) in enumerate(surfaces):
        rng = np.random.default_rng([cfg.seed, k])
        shape = (max(8, int(round(sv * t))), max(8, int(round(su * t))))
        parts.append(textured_quad(origin, eu, ev, _texture(cfg, k, shape, t, rng)))
    kind = "default room" if cfg.style == "mosaic" else f"{cfg.style} room"
    return concatenate(parts, name=f"{kind} {length:g} x {width:g} x {height:g} m, "
                                   f"seed {cfg.seed}")


def _texture(cfg: WorldConfig, surface: int, shape: tuple[int, int], texels_per_m: float,
             rng: np.random.Generator) -> np.ndarray:
    """Surface ``surface``'s texture (0 floor, 1 ceiling, 2-5 walls) in ``cfg.style``."""
    if cfg.style == "mosaic":
        return mosaic(shape, texels_per_m, rng, cfg.mosaic)
    if surface == 0:
        if cfg.style == "pitch":
            return pitch(shape, texels_per_m, rng)
        if cfg.style == "carpet":
            return carpet(shape, texels_per_m, rng)
        return concrete(shape, texels_per_m, rng)
    return paint(shape, texels_per_m, rng, grey=200.0 if surface == 1 else 175.0)
