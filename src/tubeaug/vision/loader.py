"""The World a :class:`~tubeaug.vision.world.WorldConfig` describes: the procedural room or a
mesh file."""

from __future__ import annotations

import functools

from tubeaug.vision.meshfile import load_mesh_world
from tubeaug.vision.room import default_room
from tubeaug.vision.world import World, WorldConfig


@functools.lru_cache(maxsize=4)
def _cached_room(cfg: WorldConfig) -> World:
    return default_room(cfg)


def build_world(cfg: WorldConfig | None = None) -> World:
    """The World described by ``cfg`` (the default room is cached: equal configs share one).

    Raises:
        ConfigError: for a bad file (missing, empty, not a mesh, no texture or vertex colours,
            missing texture image), naming ``world.source`` and the reason.
    """
    cfg = cfg if cfg is not None else WorldConfig()
    if cfg.is_default:
        return _cached_room(cfg)
    return load_mesh_world(cfg)
