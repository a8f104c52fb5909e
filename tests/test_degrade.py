"""Mesh degradations for the imperfection study: each does what its severity says, is seeded,
and the degraded world renders, exports and loads back."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tubeaug.errors import ConfigError
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds import degrade
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.meshfile import export_obj
from tubeaug.vision.worlds.meshops import longest_edge, subdivide, weld_ids
from tubeaug.vision.worlds.room import default_room
from tubeaug.vision.worlds.world import World, WorldConfig

SMALL = WorldConfig(room_size=(4.0, 3.0, 2.0), texels_per_m=32.0)
VIEWS = np.array([[0.2, -0.3, 1.2, 0, 0, 0, 0.0, 0.0], [-0.8, 0.4, 1.0, 0, 0, 0, 0.3, -0.2],
                  [0.9, 0.6, 1.4, 0, 0, 0, -0.4, 0.3]])


@pytest.fixture(scope="module")
def room() -> World:
    return default_room(SMALL)


def render(world: World, x: np.ndarray = VIEWS, camera: CameraConfig | None = None
           ) -> np.ndarray:
    with Renderer(world, camera) as r:
        return r.render_states(x).astype(int)


def same_image(a: np.ndarray, b: np.ndarray, tol: int = 1) -> float:
    return float(np.mean(np.abs(a - b) <= tol))


def high_frequency_energy(img: np.ndarray, cutoff: float = 0.15) -> float:
    """Spectral power per pixel above ``cutoff`` cycles per pixel (texel) of image(s) (..., H, W),
    Hann-windowed (no leakage from the image border)."""
    img = np.asarray(img, dtype=float)
    window = np.outer(np.hanning(img.shape[-2]), np.hanning(img.shape[-1]))
    power = np.abs(np.fft.fft2((img - img.mean(axis=(-2, -1), keepdims=True)) * window)) ** 2
    f = np.hypot(np.fft.fftfreq(img.shape[-2])[:, None], np.fft.fftfreq(img.shape[-1])[None, :])
    return float(power[..., f > cutoff].sum() / img.size)


def equal_worlds(a: World, b: World) -> bool:
    return (all(np.array_equal(getattr(a, k), getattr(b, k))
                for k in ("vertices", "faces", "uv", "layer", "shade"))
            and all(np.array_equal(x, y) for x, y in zip(a.textures, b.textures, strict=True)))


def welded_edge_uses(world: World) -> np.ndarray:
    ids, _ = weld_ids(world)
    f = ids[world.faces]
    edges = np.sort(np.stack([f, np.roll(f, -1, axis=1)], -1).reshape(-1, 2), axis=1)
    return np.unique(edges, axis=0, return_counts=True)[1]


def test_subdivide_keeps_the_surface_and_the_image(room: World) -> None:
    fine = subdivide(room, 0.3)
    assert room.n_triangles == 12 and fine.n_triangles > 500
    assert longest_edge(fine) <= 0.3
    assert degrade.surface_area(fine) == pytest.approx(degrade.surface_area(room), rel=1e-6)
    assert np.all(welded_edge_uses(fine) == 2)  # closed: no crack, no T-junction
    assert same_image(render(room), render(fine)) > 0.999


def test_subdivide_interpolates_uv_and_shade_linearly() -> None:
    verts = np.array([[0, 0, 0], [2, 0, 0], [0, 1.5, 0.5]], np.float32)
    uv = np.array([[0.1, 0.2], [0.9, 0.1], [0.3, 0.8]], np.float32)
    shade = np.array([0.0, 0.5, 1.0], np.float32)
    tri = World(verts, np.array([[0, 1, 2]]), uv, np.zeros(3, np.int32), shade,
                (np.zeros((4, 4), np.uint8),))
    fine = subdivide(tri, 0.2)
    assert longest_edge(fine) <= 0.2 and np.all(fine.layer == 0)
    # barycentric coordinates of every new vertex, from its position
    e = np.stack([verts[1] - verts[0], verts[2] - verts[0]], 1).astype(float)
    bary, *_ = np.linalg.lstsq(e, (fine.vertices - verts[0]).T.astype(float), rcond=None)
    w = np.vstack([1 - bary.sum(0), bary]).T  # (V, 3)
    np.testing.assert_allclose(fine.uv, w @ uv, atol=1e-5)
    np.testing.assert_allclose(fine.shade, w @ shade, atol=1e-5)


def removed_patches(before: World, after: World) -> list[float]:
    """Areas of the connected regions of ``before``'s faces missing from ``after``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    def keys(w: World) -> np.ndarray:
        return np.round(w.vertices[w.faces].mean(1), 5)

    kept = {tuple(k) for k in keys(after)}
    gone = np.array([tuple(k) not in kept for k in keys(before)])
    ids, _ = weld_ids(before)
    f = ids[before.faces[gone]]
    # faces sharing a (welded) vertex are neighbours
    face = np.repeat(np.arange(len(f)), 3)
    pairs = coo_matrix((np.ones(len(face)), (face, f.reshape(-1))))
    adj = pairs @ pairs.T
    n, label = connected_components(adj, directed=False)
    areas = before.face_areas[gone]
    return [float(areas[label == k].sum()) for k in range(n)]


@pytest.mark.parametrize("fraction", [0.1, 0.3])
def test_holes_remove_the_asked_area_in_round_patches(room: World, fraction: float) -> None:
    r = 0.3
    holed = degrade.punch_holes(room, fraction, r, seed=1)
    total = degrade.surface_area(room)
    assert 1 - degrade.surface_area(holed) / total == pytest.approx(fraction, abs=0.002)
    patches = removed_patches(subdivide(room, r / 3), holed)
    disc = np.pi * r**2
    # patches, not scattered triangles: at most ~ as many regions as discs fit in the area, and
    # almost all of the removed area in regions of at least a quarter disc
    assert len(patches) <= 2 * fraction * total / disc + 1
    big = sum(a for a in patches if a >= 0.25 * disc)
    assert big >= 0.9 * fraction * total
    assert holed.n_triangles < subdivide(room, r / 3).n_triangles


def test_holes_show_through_as_empty_image(room: World) -> None:
    holed = degrade.punch_holes(room, 0.3, 0.3, seed=2)
    assert np.mean(render(room) == 255) == 0.0  # the closed room has no hole
    assert np.mean(render(holed) == 255) > 0.05


@pytest.mark.parametrize("sigma", [0.01, 0.05])
def test_vertex_noise_has_the_asked_rms(room: World, sigma: float) -> None:
    fine = subdivide(room, 0.25)
    ids, n = weld_ids(fine)
    noisy = degrade.vertex_noise(fine, sigma, seed=0)
    d = (noisy.vertices - fine.vertices).astype(float)
    per_point = np.zeros((n, 3))
    per_point[ids] = d
    assert np.sqrt(np.mean(per_point**2, axis=0)) == pytest.approx([sigma] * 3, rel=0.05)
    # copies of a position moved together: the surface stays closed
    np.testing.assert_allclose(d, per_point[ids], atol=1e-6)
    assert weld_ids(noisy)[1] == n and np.all(welded_edge_uses(noisy) == 2)
    along = degrade.vertex_noise(fine, sigma, seed=0, direction="normal")
    d = (along.vertices - fine.vertices).astype(float)
    assert np.sqrt(np.mean(np.sum(d**2, axis=1))) == pytest.approx(sigma, rel=0.05)
    inner = np.all(np.abs(fine.vertices[:, :2]) < [1.9, 1.4], axis=1) & (fine.vertices[:, 2] == 0)
    np.testing.assert_allclose(d[inner, :2], 0, atol=1e-6)  # floor points move along z only


def test_vertex_noise_can_subdivide_first(room: World) -> None:
    noisy = degrade.vertex_noise(room, 0.02, seed=0, max_edge_m=0.25)
    assert noisy.n_triangles == subdivide(room, 0.25).n_triangles


def test_same_seed_same_world(room: World) -> None:
    for make in (lambda s: degrade.punch_holes(room, 0.1, 0.4, seed=s),
                 lambda s: degrade.vertex_noise(room, 0.02, seed=s, max_edge_m=0.5),
                 lambda s: degrade.random_misalign(room, 0.1, 2.0, 0.02, seed=s)):
        assert equal_worlds(make(3), make(3))
        assert not equal_worlds(make(3), make(4))


def test_blur_reduces_high_frequency_energy(room: World) -> None:
    floor = room.textures[0]
    energies = [high_frequency_energy(degrade.blur_textures(room, sigma_texels=s).textures[0])
                for s in (0.0, 1.0, 3.0)]
    assert energies[0] > 2 * energies[1] > 20 * energies[2]
    blurred = degrade.blur_textures(room, sigma_texels=3.0).textures[0]
    assert blurred.mean() == pytest.approx(floor.mean(), abs=1.0)
    # in metres: the same physical blur on the floor (32 texels/m) and walls (16 texels/m)
    np.testing.assert_allclose(degrade.texel_density(room), [32, 16, 16, 16, 16, 16], rtol=1e-6)
    by_m = degrade.blur_textures(room, sigma_m=0.1)
    np.testing.assert_array_equal(by_m.textures[0],
                                  degrade.blur_textures(room, sigma_texels=3.2).textures[0])
    np.testing.assert_array_equal(by_m.textures[2],
                                  degrade.blur_textures(room, sigma_texels=1.6).textures[2])
    cam = CameraConfig(width=128, height=128)
    assert (high_frequency_energy(render(by_m, camera=cam))
            < 0.5 * high_frequency_energy(render(room, camera=cam)))
    with pytest.raises(ConfigError, match="exactly one"):
        degrade.blur_textures(room, sigma_texels=1.0, sigma_m=0.1)


def test_lower_texture_resolution(room: World) -> None:
    low = degrade.downsample_textures(room, 4)
    assert [t.shape for t in low.textures] == [(round(h / 4), round(w / 4))
                                               for h, w in (t.shape for t in room.textures)]
    assert low.textures[0].shape == (24, 32)  # the 4 x 3 m floor at 32 / 4 texels per metre
    assert low.textures[0].mean() == pytest.approx(room.textures[0].mean(), abs=1.0)
    assert equal_worlds(degrade.downsample_textures(room, 1), room)
    cam = CameraConfig(width=128, height=128)
    assert (high_frequency_energy(render(low, camera=cam))
            < 0.5 * high_frequency_energy(render(room, camera=cam)))
    with pytest.raises(ConfigError, match="degrade.factor"):
        degrade.downsample_textures(room, 0.5)


@pytest.fixture(scope="module")
def big_room() -> World:
    return build_world(WorldConfig())  # 12 x 8 m: a view from 1.5 m sees only floor


def test_misalignment_moves_the_view_by_the_pinhole_pixels(big_room: World) -> None:
    from skimage.registration import phase_cross_correlation

    cam = CameraConfig()
    h, dx, dy = 1.5, 0.2, -0.1
    x = np.array([[0.0, 0.0, h, 0, 0, 0, 0, 0]])
    ref = render(big_room, x)[0].astype(float)
    moved = render(degrade.misalign(big_room, translation_m=(dx, dy, 0.0)), x)[0].astype(float)
    shift, _, _ = phase_cross_correlation(moved, ref, upsample_factor=20)
    # +x is up the image, +y to its left: moving the floor by +d moves its image up/left
    np.testing.assert_allclose(shift, [-cam.focal_px * dx / h, -cam.focal_px * dy / h], atol=0.3)
    # yaw 90 deg about the point below the camera turns the image a quarter counter-clockwise
    turned = render(degrade.misalign(big_room, rotation_deg=(0, 0, 90)), x)[0]
    assert same_image(turned, np.rot90(ref.astype(int)), tol=2) > 0.99
    # 10 % too large about the floor point below: what the camera sees from 1.5 / 1.1 m
    larger = render(degrade.misalign(big_room, scale_error=0.1), x)[0]
    closer = render(big_room, np.array([[0.0, 0.0, h / 1.1, 0, 0, 0, 0, 0]]))[0]
    assert same_image(larger, closer, tol=2) > 0.99


def test_random_misalignment_has_exactly_the_asked_sizes(room: World) -> None:
    m = degrade.random_misalign(room, 0.15, 3.0, 0.02, seed=5)
    p, q = room.vertices.astype(float), m.vertices.astype(float)
    a, *_ = np.linalg.lstsq(np.c_[p, np.ones(len(p))], q, rcond=None)
    lin, t = a[:3].T, a[3]
    s = np.cbrt(np.linalg.det(lin))
    angle = np.degrees(np.arccos((np.trace(lin / s) - 1) / 2))
    assert np.linalg.norm(t) == pytest.approx(0.15, abs=1e-5)
    assert angle == pytest.approx(3.0, abs=1e-3) and abs(s - 1) == pytest.approx(0.02, abs=1e-6)


DEGRADATIONS: dict[str, Callable[[World], World]] = {
    "subdivide": lambda w: subdivide(w, 0.5),
    "holes": lambda w: degrade.punch_holes(w, 0.2, 0.4, seed=0),
    "noise": lambda w: degrade.vertex_noise(w, 0.02, seed=0, max_edge_m=0.5),
    "blur": lambda w: degrade.blur_textures(w, sigma_m=0.05),
    "downsample": lambda w: degrade.downsample_textures(w, 3),
    "misalign": lambda w: degrade.random_misalign(w, 0.1, 2.0, 0.02, seed=0),
}


@pytest.mark.parametrize("name", sorted(DEGRADATIONS))
def test_degraded_worlds_render_export_and_load_back(room: World, tmp_path: Path,
                                                     name: str) -> None:
    world = DEGRADATIONS[name](room)
    images = render(world)
    assert images.shape == (3, 64, 64)
    loaded = build_world(WorldConfig(source=str(export_obj(world, tmp_path, name))))
    assert loaded.n_triangles == world.n_triangles
    def points(w: World) -> np.ndarray:  # the loader regroups vertices by material
        return np.unique(np.round(w.vertices, 4), axis=0)

    np.testing.assert_allclose(points(loaded), points(world), atol=1e-4)
    assert same_image(render(loaded), images, tol=1) > 0.99


@pytest.mark.parametrize(("call", "field"), [
    (lambda w: degrade.punch_holes(w, 1.0, 0.3, seed=0), "degrade.fraction"),
    (lambda w: degrade.punch_holes(w, 0.1, 0.0, seed=0), "degrade.patch_radius_m"),
    (lambda w: degrade.vertex_noise(w, -0.1, seed=0), "degrade.sigma_m"),
    (lambda w: degrade.vertex_noise(w, 0.1, seed=0, direction="up"), "degrade.direction"),
    (lambda w: subdivide(w, 0.0), "degrade.max_edge_m"),
    (lambda w: subdivide(w, 1e-3), "degrade.max_edge_m"),  # far too many triangles
    (lambda w: degrade.misalign(w, scale_error=-1.0), "degrade.scale_error"),
    (lambda w: degrade.misalign(w, translation_m=(0, 0)), "degrade.translation_m"),
])
def test_bad_severities_name_the_parameter(room: World, call, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        call(room)
    assert info.value.field == field
