"""The baked light map against the shadow maps it is baked from: the same images within the
8-bit rounding of the bake away from shadow edges, bit-identical unlit images for E = 1, and
worlds it cannot hold drawn by the shadow maps."""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage

from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.lights import Lighting, named_lighting
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.world import World, WorldConfig

CAM = CameraConfig().with_size(128)
# level views looking down at the floor from 0.6 to 2 m, across the room
DOWN = np.zeros((4, 8))
DOWN[:, :3] = [[-3.0, -2.0, 1.0], [3.0, 2.0, 2.0], [0.0, 0.0, 1.5], [-2.0, 1.0, 0.6]]
# the example lighting at 40 % (no surface reaches E = 1, so nothing clips)
DARK = named_lighting("lamps_and_window").scaled(0.4)


def _render(lighting: Lighting, light_map: bool) -> tuple[np.ndarray, bool]:
    with Renderer(WorldConfig(lighting=lighting), CAM, light_map=light_map) as r:
        assert r._shading is not None
        return r.render_states(DOWN).astype(int), r._shading.baked


def _unshadowed(lt: Lighting) -> Lighting:
    return dataclasses.replace(
        lt, suns=tuple(dataclasses.replace(s, shadows=False) for s in lt.suns),
        lamps=tuple(dataclasses.replace(p, shadows=False) for p in lt.lamps))


def test_the_light_map_draws_what_the_shadow_maps_draw() -> None:
    baked, used = _render(DARK, True)
    direct, reference = _render(DARK, False)
    assert used and not reference
    open_direct, _ = _render(_unshadowed(DARK), False)
    # a shadow edge: within 2 px of a pixel the shadows change by more than a grey level
    shadowed = np.abs(direct - open_direct) > 1
    near_edge = np.stack([ndimage.maximum_filter(s, 5) & ~ndimage.minimum_filter(s, 5)
                          for s in shadowed])
    assert shadowed.mean() > 0.02 and near_edge.mean() < 0.1  # the views see shadows
    d = np.abs(baked - direct)
    # the bake rounds each texel to 8 bits before the view rounds again: 1 grey level, 2 at
    # a few fixed-point filter corners
    assert d[~near_edge].max() <= 2 and (d[~near_edge] <= 1).mean() > 0.995
    open_baked, _ = _render(_unshadowed(DARK), True)
    assert np.abs(open_baked - open_direct).max() <= 2


def test_ambient_one_bakes_the_unlit_textures_bit_for_bit() -> None:
    with Renderer(WorldConfig(), CAM) as unlit:
        plain = unlit.render_states(DOWN)
    baked, used = _render(Lighting(ambient=1.0), True)
    assert used and np.array_equal(baked, plain)


def test_untextured_or_repeating_worlds_are_shaded_by_the_shadow_maps() -> None:
    room = build_world(WorldConfig())
    untextured = dataclasses.replace(room, layer=np.where(room.layer == 0, -1, room.layer),
                                     lighting=DARK)
    tiled = World(room.vertices, room.faces, room.uv * 2.0, room.layer, room.shade,
                  room.textures, lighting=DARK)
    n = len(room.vertices)  # every surface twice, 1 cm apart: two triangles on each texel
    doubled = World(np.concatenate([room.vertices, room.vertices + [0.0, 0.0, 0.01]]),
                    np.concatenate([room.faces, room.faces + n]), np.tile(room.uv, (2, 1)),
                    np.tile(room.layer, 2), np.tile(room.shade, 2), room.textures,
                    lighting=DARK)
    for world in (untextured, tiled, doubled):
        with Renderer(world, CAM) as r:
            assert r._shading is not None and not r._shading.baked


def test_a_second_renderer_of_a_lit_world_reuses_its_bake_and_draws_the_same() -> None:
    import tubeaug.vision.render.renderer as renderer_module
    from tubeaug.bench.render import sample_states

    world = WorldConfig(lighting="lamps_and_window")
    x = sample_states(6, seed=9)
    renderer_module._BAKED.clear()
    with Renderer(world, CameraConfig().with_size(32)) as r:
        first = r.render_states(x)
    assert len(renderer_module._BAKED) == 1
    baked = next(iter(renderer_module._BAKED.values()))
    with Renderer(world, CameraConfig().with_size(32)) as r:
        again = r.render_states(x)
    assert next(iter(renderer_module._BAKED.values())) is baked  # not baked again
    renderer_module._BAKED.clear()
    with Renderer(world, CameraConfig().with_size(32)) as r:
        fresh = r.render_states(x)
    assert np.array_equal(first, again) and np.array_equal(again, fresh)
