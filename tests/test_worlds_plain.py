"""The texture-poor procedural rooms: a striped pitch and a plain concrete floor with markers,
placed like the default room, with the texture statistics that make them hard."""

from __future__ import annotations

import numpy as np
import pytest

from tubeaug.errors import ConfigError
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.textures.plain import (
    CarpetLook,
    ConcreteLook,
    PitchLook,
    carpet,
    concrete,
    pitch,
)
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.world import WorldConfig

TPM = 64.0  # texels per metre of the test textures
SHAPE = (int(8 * TPM), int(12 * TPM))  # the default room's floor, 12 x 8 m


def test_pitch_stripes_alternate_at_their_width_with_a_low_contrast() -> None:
    look = PitchLook()
    tex = pitch(SHAPE, TPM, np.random.default_rng(0), look).astype(float)
    inner = tex[int(1.0 * TPM):int(3.0 * TPM)]  # rows between the boundary and the circle
    columns = np.median(inner, axis=0)
    stripe = int(look.stripe_m * TPM)
    k = np.arange(1, SHAPE[1] // stripe - 1)  # stripes away from the boundary lines
    centres = k * stripe + stripe // 2
    light, dark = columns[centres[k % 2 == 1]], columns[centres[k % 2 == 0]]
    assert np.all(light - dark.mean() > 8) and np.all(light - dark.mean() < 20)
    assert np.ptp(dark) <= 3 and np.ptp(light) <= 3  # every stripe of a kind alike: periodic
    lines = tex > 200
    line_area = lines.mean() * 12 * 8  # [m^2]: boundary 40 m, half-way line 7 m, circle 9.4 m
    assert 0.7 * 56.4 * look.line_m < line_area < 1.3 * 56.4 * look.line_m


def test_pitch_is_symmetric_under_a_half_turn() -> None:
    tex = pitch(SHAPE, TPM, np.random.default_rng(0)).astype(float)
    turned = tex[::-1, ::-1]
    # stripes of 1 m tile 12 m evenly: a half turn swaps light and dark only at its phase,
    # lines and circle map onto themselves; the grain differs
    lines = (tex > 200) & (turned > 200)
    assert lines.sum() > 0.8 * (tex > 200).sum()


def test_concrete_floor_is_one_grey_but_for_its_few_markers() -> None:
    look = ConcreteLook()
    tex = concrete(SHAPE, TPM, np.random.default_rng(0), look).astype(float)
    tape = tex < 90
    floor = tex[~tape]
    assert abs(floor.mean() - look.grey) < 2 and floor.std() < 6
    cross_m2 = 2 * 2 * look.marker_m * look.marker_width_m  # two arms of 2 * marker_m
    area = tape.mean() * 12 * 8
    assert 0.6 * look.markers * cross_m2 < area < 1.1 * look.markers * cross_m2
    again = concrete(SHAPE, TPM, np.random.default_rng(0), look)
    assert np.array_equal(again, tex.astype(np.uint8))  # a function of the seed


def test_carpet_tiles_repeat_in_x_and_y_as_a_faint_checkerboard_with_seams() -> None:
    look = CarpetLook()
    tex = carpet(SHAPE, TPM, np.random.default_rng(0), look).astype(float)
    tile = int(look.tile_m * TPM)
    centre = tile // 2
    # tile centres, rows from the top: the checkerboard's two grey levels, 8 apart
    medians = np.array([[np.median(tex[r * tile + centre - 8:r * tile + centre + 8,
                                       c * tile + centre - 8:c * tile + centre + 8])
                         for c in range(SHAPE[1] // tile)] for r in range(SHAPE[0] // tile)])
    parity = np.add.outer(np.arange(medians.shape[0]), np.arange(medians.shape[1])) % 2
    a, b = medians[parity == 0], medians[parity == 1]
    assert abs(abs(a.mean() - b.mean()) - (look.tile_grey[1] - look.tile_grey[0])) < 1.5
    assert a.std() < 1.5 and b.std() < 1.5  # every tile of a kind alike: periodic in x and y
    seams = tex < look.seam_grey + 6
    # one seam line per tile side, both directions: about 2 * seam / tile of the area
    assert 0.5 * 2 * look.seam_m / look.tile_m < seams.mean() < 2.0 * 2 * look.seam_m / look.tile_m
    with pytest.raises(ConfigError, match=r"world\.carpet"):
        CarpetLook(seam_m=0.6)


def test_texture_poor_rooms_share_the_default_rooms_geometry() -> None:
    default = build_world(WorldConfig())
    for style in ("pitch", "concrete", "carpet"):
        w = build_world(WorldConfig(style=style))
        assert np.array_equal(w.vertices, default.vertices)
        assert np.array_equal(w.faces, default.faces) and np.array_equal(w.uv, default.uv)
        assert [t.shape for t in w.textures] == [t.shape for t in default.textures]
        assert int(max(t.max() for t in w.textures)) <= 240  # white is "no surface"
        assert style in w.name


def test_unknown_room_style_is_refused_naming_the_field() -> None:
    with pytest.raises(ConfigError, match=r"world\.style"):
        WorldConfig(style="rug")  # type: ignore[arg-type]


def test_texture_poor_rooms_give_structure_from_motion_few_features() -> None:
    import cv2

    cam = CameraConfig(fov_deg=115.6, width=320, height=240)
    x = np.zeros((6, 8))
    x[:, 0], x[:, 1], x[:, 2] = np.linspace(-3, 3, 6), np.linspace(-1, 1, 6), 1.5
    sift = cv2.SIFT_create()
    counts = {}
    for style in ("mosaic", "pitch", "concrete"):
        with Renderer(WorldConfig(style=style), cam) as r:
            images = r.render_states(x)
        counts[style] = np.median([len(sift.detect(im, None)) for im in images])
    assert counts["pitch"] < counts["mosaic"] / 4, counts
    assert counts["concrete"] < counts["mosaic"] / 4, counts
