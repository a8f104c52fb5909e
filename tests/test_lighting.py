"""Light in the worlds: the unlit default is unchanged, Lambertian shading and cast shadows
agree with their formulas, sources add in linear radiance, and bad lights are refused."""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tubeaug.bench.render import sample_states
from tubeaug.errors import ConfigError
from tubeaug.vision.camera.pinhole import CameraConfig, camera_poses
from tubeaug.vision.render.pool import RendererPool
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.lights import (
    FAMILIES,
    LEVELS,
    AreaLamp,
    Lighting,
    Occluder,
    Opening,
    PointLamp,
    Sun,
    lamps_and_window,
    named_lighting,
)
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.meshfile import export_obj
from tubeaug.vision.worlds.world import Degradation, World, WorldConfig

ALBEDO = 0.5  # the test floor's vertex shade
#: A downward camera 1.5 m above the floor's centre: pixel (u, v) sees the floor point
#: (x, y) = (-(v - cy), -(u - cx)) * 1.5 / f (the camera's x is the world's -y, its y the -x).
CAM = CameraConfig(width=96, height=96, fov_deg=90.0)
HEIGHT = 1.5


def floor_world(lighting: Lighting | None, half: float = 20.0) -> World:
    """An untextured floor z = 0 of side 2 half [m] with shade ALBEDO, lit by ``lighting``."""
    v = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]],
                 np.float32)
    return World(v, np.array([[0, 1, 2], [0, 2, 3]], np.int32), np.zeros((4, 2), np.float32),
                 np.full(4, -1, np.int32), np.full(4, ALBEDO, np.float32), (), "floor",
                 lighting)


def render_floor(lighting: Lighting | None, half: float = 20.0) -> np.ndarray:
    """The floor (side 2 half [m]) seen from CAM at HEIGHT above its centre: (H, W) grey
    levels as floats."""
    x = np.zeros((1, 8))
    x[0, 2] = HEIGHT
    with Renderer(floor_world(lighting, half), CAM) as r:
        return r.render_states(x)[0].astype(float)


def floor_points() -> np.ndarray:
    """(H, W, 2) floor point (x, y) [m] seen at each pixel centre from CAM at HEIGHT above the
    origin."""
    f = CAM.focal_px
    cx, cy = CAM.principal_point
    v, u = np.mgrid[0:CAM.height, 0:CAM.width].astype(float)
    pose = camera_poses(np.array([[0.0, 0, HEIGHT, 0, 0, 0, 0, 0]]), CAM)[0]
    rays = np.stack([(u - cx) / f, (v - cy) / f, np.ones_like(u)], -1) @ pose[:3, :3].T
    t = -pose[2, 3] / rays[..., 2]
    return pose[:2, 3] + t[..., None] * rays[..., :2]


def test_the_default_world_is_unlit() -> None:
    assert WorldConfig().lighting is None and build_world(WorldConfig()).lighting is None
    with Renderer(WorldConfig()) as r:
        assert not r.lit


#: sha256[:16] of unlit images (8 states, seed 11) rendered before lighting existed, on the
#: machine whose GL renderer and version are the key: (world, width, layout) -> (batch, single)
UNLIT_HASHES = {
    ("llvmpipe (LLVM 15.0.6, 256 bits)", "4.5 (Core Profile) Mesa 22.3.6"): {
        ("room", 64, "layers"): ("900daddad5399ca8", "f0fb38637fc2edba"),
        ("room", 64, "tiles"): ("670495054320ce25", "f0fb38637fc2edba"),
        ("room", 96, "layers"): ("5ff943814b06090d", "baed2020238eaf19"),
        ("room", 96, "tiles"): ("1640c3262f0ac53d", "baed2020238eaf19"),
        ("mesh", 64, "layers"): ("0d820256b440f033", "e7b7790ea5fca14c"),
        ("mesh", 64, "tiles"): ("3de25f753158171e", "e7b7790ea5fca14c"),
        ("mesh", 96, "layers"): ("8ba81198320763af", "9087db672cc61d13"),
        ("mesh", 96, "tiles"): ("00581950db890b5e", "9087db672cc61d13"),
    }}


@pytest.fixture(scope="module")
def worlds(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, WorldConfig]]:
    """The default room and a mesh file world (another seed's room, subdivided, as OBJ)."""
    d = tmp_path_factory.mktemp("mesh")
    obj = export_obj(build_world(WorldConfig(seed=5, degrade=Degradation(max_edge_m=1.0))),
                     Path(d), "room")
    yield {"room": WorldConfig(), "mesh": WorldConfig(source=str(obj))}


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(a.tobytes()).hexdigest()[:16]


@pytest.mark.parametrize("layout", ["layers", "tiles"])
@pytest.mark.parametrize("width", [64, 96])
@pytest.mark.parametrize("name", ["room", "mesh"])
def test_unlit_images_are_bit_identical_to_before_and_ambient_one_reproduces_them(
        worlds: dict[str, WorldConfig], name: str, width: int, layout: str) -> None:
    cam = CameraConfig() if width == 64 else CameraConfig(width=96, height=72, fov_deg=120.0)
    x = sample_states(8, seed=11)
    with Renderer(worlds[name], cam, layout=layout) as r:
        unlit, one = r.render_states(x), r.render_states(x[:1])
        key = (r.gl_renderer, str(r._context().info["GL_VERSION"]))
    lit_cfg = dataclasses.replace(worlds[name], lighting=Lighting(ambient=1.0))
    with Renderer(lit_cfg, cam, layout=layout) as r:
        assert r.lit
        assert np.array_equal(r.render_states(x), unlit)  # the lit shader at E = 1
        assert np.array_equal(r.render_states(x[:1]), one)
    if key not in UNLIT_HASHES:
        pytest.skip(f"unlit hashes were recorded on another GL ({key})")
    assert (_digest(unlit), _digest(one)) == UNLIT_HASHES[key][(name, width, layout)]


@pytest.mark.parametrize("zenith", [0.0, 30.0, 50.0, 70.0])
def test_a_sun_lights_the_floor_by_albedo_times_cos_zenith(zenith: float) -> None:
    img = render_floor(Lighting(suns=(Sun.at(zenith, 30.0, 1.0),)))
    expected = 255 * ALBEDO * math.cos(math.radians(zenith))
    assert np.abs(img - expected).max() <= 0.51  # 8-bit rounding of the exact value


def test_a_point_lamp_falls_off_as_cos_over_d_squared() -> None:
    lamp = PointLamp((0.4, -0.3, 1.2), 0.6)
    down = PointLamp((0.4, -0.3, 1.2), 0.6, axis=(0.0, 0.0, -1.0), name="downlight")
    pts = floor_points()
    d = np.concatenate([pts - np.array([0.4, -0.3]), np.full(pts.shape[:2] + (1,), -1.2)], -1)
    r = np.linalg.norm(d, axis=-1)
    cos = 1.2 / r
    for light, g in ((lamp, 1.0), (down, cos)):
        img = render_floor(Lighting(lamps=(light,)))
        expected = np.minimum(255 * ALBEDO * light.intensity * g * cos / r ** 2, 255)
        # the fragment's interpolated position differs from the pixel centre's floor point by
        # float rounding only
        assert np.abs(img - expected).max() <= 0.6
        assert img.max() - img.min() > 20  # the fall-off is visible at this height


def test_ambient_adds_a_constant_and_sources_add_in_linear_radiance_before_clipping() -> None:
    sun = Sun.at(40.0, 0.0, 0.5)
    lamp = PointLamp((0.0, 0.5, 1.0), 0.25)
    a = render_floor(Lighting(suns=(sun,)))
    b = render_floor(Lighting(lamps=(lamp,)))
    both = render_floor(Lighting(ambient=0.2, suns=(sun,), lamps=(lamp,)))
    assert np.abs(render_floor(Lighting(ambient=0.2, suns=(sun,))) - a
                  - 255 * ALBEDO * 0.2).max() <= 1.01
    assert np.abs(both - (a + b + 255 * ALBEDO * 0.2)).max() <= 1.51  # three roundings
    # clipped at 1 after the sum: an ambient of 3 on albedo 0.5 saturates
    assert np.all(render_floor(Lighting(ambient=3.0)) == 255)


def _inside(pts: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.all((pts >= lo) & (pts <= hi), axis=-1)


def _edge_distance(pts: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Distance [m] of floor points from the boundary of the box [lo, hi]."""
    inside = np.minimum(pts - lo, hi - pts).min(-1)
    outside = np.linalg.norm(np.maximum(np.maximum(lo - pts, pts - hi), 0), axis=-1)
    return np.where(inside > 0, inside, outside)


@pytest.mark.parametrize("pcf", [0, 1])
def test_an_occluder_shadows_exactly_its_projection_along_the_sun(pcf: int) -> None:
    zenith, azimuth, h = 35.0, 20.0, 0.8
    sun = Sun.at(zenith, azimuth, 0.8)
    lo_o, size = np.array([-0.5, -0.6]), np.array([1.0, 0.8])
    occ = Occluder((lo_o[0], lo_o[1], h), (size[0], 0, 0), (0, size[1], 0))
    img = render_floor(Lighting(ambient=0.1, suns=(sun,), occluders=(occ,), pcf=pcf,
                                shadow_map_px=1024), half=6.0)
    shift = -h * math.tan(math.radians(zenith)) * np.array(
        [math.cos(math.radians(azimuth)), math.sin(math.radians(azimuth))])
    lo, hi = lo_o + shift, lo_o + size + shift  # the occluder's shadow on z = 0
    pts = floor_points()
    predicted = _inside(pts, lo, hi)
    dark = img < 255 * ALBEDO * (0.1 + 0.4 * math.cos(math.radians(zenith)))
    assert 0.03 < predicted.mean() < 0.5
    pixel_m = HEIGHT / CAM.focal_px
    wrong = dark != predicted
    # disagreements only within a pixel and two shadow texels (and the PCF kernel) of the edge
    texel_m = 15.0 / 1024  # the map spans the 12 m floor seen at 35 deg: under 15 m a side
    assert np.all(_edge_distance(pts[wrong], lo, hi) < pixel_m + (2 + pcf) * texel_m)
    assert wrong.mean() < 0.02
    assert np.abs(img[predicted & (_edge_distance(pts, lo, hi) > 0.1)]
                  - 255 * ALBEDO * 0.1).max() <= 0.51  # full shadow: the ambient light only


def test_an_occluder_shadows_its_central_projection_from_a_lamp() -> None:
    lamp_p, h = np.array([0.2, 0.1, 1.4]), 0.7
    lo_o, size = np.array([-0.35, -0.3]), np.array([0.5, 0.45])
    occ = Occluder((lo_o[0], lo_o[1], h), (size[0], 0, 0), (0, size[1], 0))
    img = render_floor(Lighting(lamps=(PointLamp(tuple(lamp_p), 1.0),), occluders=(occ,)),
                       half=6.0)
    k = lamp_p[2] / (lamp_p[2] - h)  # the occluder's corners seen from the lamp, on z = 0
    lo, hi = lamp_p[:2] + k * (lo_o - lamp_p[:2]), lamp_p[:2] + k * (lo_o + size - lamp_p[:2])
    pts = floor_points()
    predicted = _inside(pts, lo, hi)
    dark = img == 0
    wrong = dark != predicted
    assert 0.03 < predicted.mean() < 0.5
    pixel_m = HEIGHT / CAM.focal_px
    assert np.all(_edge_distance(pts[wrong], lo, hi) < pixel_m + 0.02)
    assert wrong.mean() < 0.02


def test_a_closed_room_blocks_the_sun_and_a_window_lets_it_onto_the_floor() -> None:
    room = build_world(WorldConfig())
    x = np.zeros((1, 8))
    x[0, :3] = (3.5, 0.0, 2.0)
    sun = Sun.at(50.0, 0.0, 0.8)
    shut = Lighting(suns=(sun,))
    window = lamps_and_window().openings
    with Renderer(dataclasses.replace(room, lighting=shut)) as r:
        assert r.render_states(x).max() == 0  # walls and ceiling shade the whole floor
    with Renderer(dataclasses.replace(room, lighting=dataclasses.replace(
            shut, openings=window))) as r:
        assert (r.render_states(x) > 0).mean() > 0.05  # the window's patch of sunlight


def test_lit_rendering_is_deterministic_and_a_pool_draws_the_same_bytes() -> None:
    cfg = dataclasses.replace(WorldConfig(), lighting=lamps_and_window())
    x = sample_states(16, seed=2)
    with Renderer(cfg) as a, Renderer(cfg) as b:
        first = a.render_states(x)
        assert np.array_equal(first, a.render_states(x))
        assert np.array_equal(first, b.render_states(x))
        assert np.array_equal(first[3:4], a.render_states(x[3:4]))
    with RendererPool(cfg, workers=2) as pool:
        assert np.array_equal(pool.render_states(x), first)


def test_the_example_lighting_is_not_uniform_and_each_family_changes_the_image() -> None:
    base = named_lighting("lamps_and_window")
    assert base == lamps_and_window()
    room = build_world(WorldConfig())
    x = sample_states(8, seed=4)
    with Renderer(room) as r:
        unlit = r.render_states(x).astype(float)
    def images(lt: Lighting) -> np.ndarray:
        with Renderer(dataclasses.replace(room, lighting=lt)) as r:
            return r.render_states(x).astype(float)
    lit = images(base)
    ratio = lit[unlit > 40] / unlit[unlit > 40]
    assert ratio.std() > 0.1  # brightness varies across the room
    for name, family in FAMILIES.items():
        levels = [family(base, level) for level in LEVELS]
        assert levels[0] != base and levels[1] != levels[0], name
        diffs = [np.abs(images(lt) - lit).mean() for lt in levels]
        assert diffs[0] > 0.5 and diffs[1] > 0.5, (name, diffs)
    assert images(FAMILIES["dimmed"](base, 2)).mean() < images(FAMILIES["dimmed"](base, 1)).mean()


def test_an_area_lamp_is_its_point_samples() -> None:
    panel = AreaLamp((0.0, 0.0, 1.2), (0.4, 0, 0), (0, -0.4, 0), 0.8, samples=2)
    samples = panel.point_lamps()
    assert len(samples) == 4 and math.isclose(sum(p.intensity for p in samples), 0.8)
    assert all(p.axis == (0.0, 0.0, -1.0) for p in samples)
    assert np.array_equal(render_floor(Lighting(area_lamps=(panel,))),
                          render_floor(Lighting(lamps=tuple(samples))))


@pytest.mark.parametrize(("make", "field"), [
    (lambda: PointLamp((0.0, 0.0, -0.1)), "lighting.lamp.position"),
    (lambda: PointLamp((0.0, 0.0, 2.0), -1.0), "lighting.lamp.intensity"),
    (lambda: PointLamp((0.0, 0.0, 2.0), float("nan")), "lighting.lamp.intensity"),
    (lambda: PointLamp((0.0, 0.0, 2.0), 1.0, axis=(0.0, 0.0, 0.0)), "lighting.lamp.axis"),
    (lambda: Sun((0.0, 0.0, 0.0)), "lighting.sun.direction"),
    (lambda: Sun((1.0, 0.0, -0.2)), "lighting.sun.direction"),
    (lambda: Sun(irradiance=float("inf")), "lighting.sun.irradiance"),
    (lambda: AreaLamp((0.0, 0.0, 0.1), (1.0, 0, 0), (0, 0, 1.0)), "lighting.area_lamp.centre"),
    (lambda: AreaLamp(edge_u=(1.0, 0, 0), edge_v=(2.0, 0, 0)), "lighting.area_lamp.edge_u"),
    (lambda: Lighting(ambient=-0.1), "lighting.ambient"),
    (lambda: Lighting(lamps=(PointLamp(), PointLamp())), "lighting.name"),
    (lambda: Opening(edge_u=(0.0, 0, 0)), "lighting.opening.edge_u"),
    (lambda: WorldConfig(lighting="lamps"), "world.lighting"),  # type: ignore[arg-type]
    (lambda: named_lighting("disco"), "world.lighting"),
    (lambda: FAMILIES["dimmed"](lamps_and_window(), 3), "lighting.family.dimmed"),
])
def test_bad_lights_are_refused_naming_the_field(make: object, field: str) -> None:
    with pytest.raises(ConfigError) as err:
        make()  # type: ignore[operator]
    assert err.value.field == field
