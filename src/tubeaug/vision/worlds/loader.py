"""The World a :class:`~tubeaug.vision.worlds.world.WorldConfig` describes: the procedural room or a
mesh file."""

from __future__ import annotations

import dataclasses
import functools

from tubeaug.vision.worlds.degrade import apply_degradation
from tubeaug.vision.worlds.meshfile import load_mesh_world
from tubeaug.vision.worlds.room import default_room
from tubeaug.vision.worlds.world import World, WorldConfig


@functools.lru_cache(maxsize=4)
def _cached_room(cfg: WorldConfig) -> World:
    return default_room(cfg)


def build_world(cfg: WorldConfig | None = None) -> World:
    """The World described by ``cfg``, degraded if ``cfg.degrade`` says so (the default room and
    degraded worlds are cached: equal configs share one), lit by ``cfg.lighting`` (the geometry
    and textures are built without it, so a change of light builds nothing again).

    Raises:
        ConfigError: for a bad file (missing, empty, not a mesh, no texture or vertex colours,
            missing texture image), naming ``world.source`` and the reason.
    """
    cfg = cfg if cfg is not None else WorldConfig()
    if cfg.light is not None:
        return dataclasses.replace(build_world(dataclasses.replace(cfg, lighting=None)),
                                   lighting=cfg.light)
    if cfg.degrade is not None:
        return _degraded(cfg)
    if cfg.is_default:
        return _cached_room(cfg)
    return load_mesh_world(cfg)


@functools.lru_cache(maxsize=4)
def _degraded(cfg: WorldConfig) -> World:
    assert cfg.degrade is not None
    return apply_degradation(build_world(dataclasses.replace(cfg, degrade=None)), cfg.degrade)
