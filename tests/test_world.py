"""Worlds: the procedural room, mesh files of each format, and every bad input."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from tubeaug.errors import ConfigError
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.meshfile import export_obj
from tubeaug.vision.worlds.room import default_room
from tubeaug.vision.worlds.world import World, WorldConfig, textured_quad

HALF_DARK = np.vstack([np.full((32, 64), 30, np.uint8), np.full((32, 64), 220, np.uint8)])


def floor_quad_mesh(texture: np.ndarray | None = None, colors: np.ndarray | None = None
                    ) -> trimesh.Trimesh:
    """A 2 x 2 m quad at z = 0 centred on the origin; u along +x, v along +y."""
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    if texture is not None:
        uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
        visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.fromarray(texture).convert("RGB"))
        return trimesh.Trimesh(v, f, visual=visual, process=False)
    return trimesh.Trimesh(v, f, vertex_colors=colors, process=False)


@pytest.fixture(scope="module")
def view_from_above() -> Iterator:
    """Render a World from 1 m above the origin, looking down (64 x 64)."""
    renderers: list[Renderer] = []

    def render(world: World, x: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        r = Renderer(world, CameraConfig(), max_batch=4)
        renderers.append(r)
        return r.render_states(np.array([[x[0], x[1], 1.0, 0, 0, 0, 0, 0]]))[0]

    yield render
    for r in renderers:
        r.close()


def test_default_room_geometry_and_textures() -> None:
    w = build_world(WorldConfig())
    assert w.n_triangles == 12
    np.testing.assert_allclose(w.bounds, [[-6, -4, 0], [6, 4, 3.5]])
    # the room encloses the flight constraint box with at least 0.5 m to spare on every side
    from tubeaug.sim.outcome import StateConstraints

    lo, hi = StateConstraints().as_box()
    assert np.all(w.bounds[0] <= lo[:3] - np.array([0.5, 0.5, 0.5]))
    assert np.all(w.bounds[1] >= hi[:3] + 0.5)
    assert len(w.textures) == 6
    assert w.textures[0].shape == (1024, 1536)  # floor, 128 texels/m
    floor = w.textures[0]
    assert floor.max() <= 240 and floor.min() >= 8  # 255 is reserved for "no surface"
    assert floor.std() > 25  # real contrast, not a flat grey


def test_default_room_is_deterministic_from_its_seed() -> None:
    small = {"room_size": (2.0, 1.5, 1.0), "texels_per_m": 32.0}
    a = default_room(WorldConfig(seed=3, **small))
    b = default_room(WorldConfig(seed=3, **small))
    c = default_room(WorldConfig(seed=4, **small))
    assert all(np.array_equal(x, y) for x, y in zip(a.textures, b.textures, strict=True))
    assert not np.array_equal(a.textures[0], c.textures[0])


def test_textured_obj_loads_with_transform_and_renders_upright(tmp_path: Path,
                                                               view_from_above) -> None:
    floor_quad_mesh(texture=HALF_DARK).export(tmp_path / "quad.obj")
    assert (tmp_path / "material.mtl").exists()
    cfg = WorldConfig(source=str(tmp_path / "quad.obj"), scale=2.0, rotation_deg=(0, 0, 90),
                      translation=(0.5, 0.0, 0.0))
    w = build_world(cfg)
    assert w.n_triangles == 2 and len(w.textures) == 1
    # scale 2, yaw 90 deg, then +0.5 m in x: the 4 x 4 m quad centred on (0.5, 0)
    np.testing.assert_allclose(w.bounds, [[-1.5, -2, 0], [2.5, 2, 0]], atol=1e-6)
    # the image's top rows (dark) lie at v = 1, i.e. +y before the yaw, so -x after it;
    # the camera shows -x at the bottom of the image
    w_plain = build_world(WorldConfig(source=str(tmp_path / "quad.obj")))
    img = view_from_above(w_plain)
    left, right = img[16:48, 8:26].mean(), img[16:48, 38:56].mean()
    # without the yaw, dark is at +y, which is the image's left
    assert left == pytest.approx(30, abs=3) and right == pytest.approx(220, abs=3)
    img = view_from_above(w, (0.5, 0.0))
    top, bottom = img[8:26, 16:48].mean(), img[38:56, 16:48].mean()
    assert bottom == pytest.approx(30, abs=3) and top == pytest.approx(220, abs=3)


def test_hand_written_multi_material_obj_renders_its_textures_unmodulated(
        tmp_path: Path, view_from_above) -> None:
    # laid out like a Meshroom export: one atlas per material, Kd 0.6, normals, v/vt/vn faces
    for name, value in (("texture_1001.png", 50), ("texture_1002.png", 200)):
        Image.fromarray(np.full((8, 8, 3), value, np.uint8)).save(tmp_path / name)
    (tmp_path / "texturedMesh.mtl").write_text(
        "".join(f"newmtl TextureAtlas_{k}\nKa 0.6 0.6 0.6\nKd 0.6 0.6 0.6\nKs 0 0 0\nd 1.0\n"
                f"illum 2\nmap_Kd texture_{k}.png\n\n" for k in (1001, 1002)))
    obj = ["mtllib texturedMesh.mtl"]
    obj += [f"v {x} {y} 0" for x, y in ((-1, -1), (0, -1), (0, 1), (-1, 1), (1, -1), (1, 1))]
    obj += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1", "vn 0 0 1"]
    obj += ["usemtl TextureAtlas_1001", "f 1/1/1 2/2/1 3/3/1", "f 1/1/1 3/3/1 4/4/1",
            "usemtl TextureAtlas_1002", "f 2/1/1 5/2/1 6/3/1", "f 2/1/1 6/3/1 3/4/1"]
    (tmp_path / "texturedMesh.obj").write_text("\n".join(obj) + "\n")
    w = build_world(WorldConfig(source=str(tmp_path / "texturedMesh.obj")))
    assert w.n_triangles == 4 and len(w.textures) == 2
    img = view_from_above(w).astype(int)
    # x < 0 (texture 1001) is the bottom of the image, x > 0 (texture 1002) the top
    assert np.all(np.abs(img[40:56, 16:48] - 50) <= 1)
    assert np.all(np.abs(img[8:24, 16:48] - 200) <= 1)


def test_glb_loads_and_renders_like_the_obj(tmp_path: Path, view_from_above) -> None:
    floor_quad_mesh(texture=HALF_DARK).export(tmp_path / "quad.glb")
    img = view_from_above(build_world(WorldConfig(source=str(tmp_path / "quad.glb"))))
    left, right = img[16:48, 8:26].mean(), img[16:48, 38:56].mean()
    # trimesh's default 102/255 material factor must not darken the texture
    assert left == pytest.approx(30, abs=3) and right == pytest.approx(220, abs=3)


def test_ply_vertex_colours_render_as_luminance(tmp_path: Path, view_from_above) -> None:
    red = np.tile([255, 0, 0, 255], (4, 1)).astype(np.uint8)
    floor_quad_mesh(colors=red).export(tmp_path / "quad.ply")
    w = build_world(WorldConfig(source=str(tmp_path / "quad.ply")))
    assert w.textures == () and np.all(w.layer == -1)
    img = view_from_above(w)
    assert np.all(np.abs(img[8:56, 8:56].astype(int) - round(0.299 * 255)) <= 1)


def test_white_where_the_mesh_has_no_surface(tmp_path: Path, view_from_above) -> None:
    floor_quad_mesh(texture=HALF_DARK).export(tmp_path / "quad.obj")
    w = build_world(WorldConfig(source=str(tmp_path / "quad.obj")))
    assert np.all(view_from_above(w, (20.0, 0.0)) == 255)  # far beside the quad
    # 1 m up, the 2 x 2 m quad fills only the centre of the 100 deg view
    img = view_from_above(w)
    assert np.all(img[0, :] == 255) and np.all(img[:, -1] == 255) and img[32, 32] < 255


def test_default_room_survives_an_obj_round_trip(tmp_path: Path) -> None:
    room = build_world(WorldConfig())
    path = export_obj(room, tmp_path, "room")
    loaded = build_world(WorldConfig(source=str(path)))
    assert loaded.n_triangles == room.n_triangles
    x = np.array([[0.3, -0.4, 1.5, 0, 0, 0, 0.1, -0.2], [-3.5, 2.0, 1.0, 0, 0, 0, 0.4, 0.3]])
    with Renderer(room) as r1, Renderer(loaded) as r2:
        a, b = r1.render_states(x).astype(int), r2.render_states(x).astype(int)
    assert np.mean(np.abs(a - b) <= 1) > 0.999


def checkerboard(period: float) -> World:
    """A 10 x 6 m floor with a checkerboard of ``period`` (one dark + one bright square)."""
    tpm = 64
    yy, xx = np.mgrid[0:6 * tpm, 0:10 * tpm] / tpm
    img = np.where((np.floor(xx / (period / 2)) + np.floor(yy / (period / 2))) % 2, 200, 50)
    return textured_quad(np.array([-5, -3, 0.0]), np.array([10, 0, 0.0]), np.array([0, 6, 0.0]),
                         img.astype(np.uint8))


def max_ncc_between_distinct_views(world: World, step: float = 0.5) -> float:
    """Largest normalised cross-correlation of views at 1.5 m whose positions differ >= step."""
    gx, gy = np.meshgrid(np.arange(-2.5, 2.51, step), np.arange(-1.0, 1.01, step))
    x = np.zeros((gx.size, 8))
    x[:, 0], x[:, 1], x[:, 2] = gx.ravel(), gy.ravel(), 1.5
    with Renderer(world) as r:
        v = r.render_states(x).reshape(len(x), -1).astype(float)
    v = (v - v.mean(1, keepdims=True)) / v.std(1, keepdims=True)
    ncc = v @ v.T / v.shape[1]
    far = np.hypot(x[:, None, 0] - x[None, :, 0], x[:, None, 1] - x[None, :, 1]) >= step - 1e-9
    return float(ncc[far].max())


def test_default_room_views_are_locally_unique() -> None:
    # every pair of views >= 0.5 m apart is clearly different ...
    assert max_ncc_between_distinct_views(build_world(WorldConfig())) < 0.8
    # ... which a periodic floor fails: views one period apart are identical
    assert max_ncc_between_distinct_views(checkerboard(period=0.5)) > 0.99


def _write(path: Path, data: str | bytes) -> Path:
    if isinstance(data, bytes):
        path.write_bytes(data)
    else:
        path.write_text(data)
    return path


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (lambda d: d / "missing.obj", "does not exist"),
        (lambda d: _write(d / "empty.obj", ""), "is empty"),
        (lambda d: d, "is not a file"),
        (lambda d: _write(d / "notes.txt", "hi"), "unsupported format"),
        (lambda d: _write(d / "junk.obj", "hello\nworld\n"), "contains no geometry"),
        (lambda d: _write(d / "junk.glb", b"\x89PNG not a glb"), "could not be read as a mesh"),
        (lambda d: _write(d / "junk.ply", "not a ply"), "could not be read as a mesh"),
    ],
)
def test_bad_files_raise_one_clear_error(tmp_path: Path, make, reason: str) -> None:
    path = make(tmp_path)
    with pytest.raises(ConfigError) as info:
        build_world(WorldConfig(source=str(path)))
    assert info.value.field == "world.source"
    assert str(path) in str(info.value) and reason in str(info.value)


def test_texture_less_meshes_and_point_clouds_are_refused(tmp_path: Path) -> None:
    bare = floor_quad_mesh(colors=None)
    bare.export(tmp_path / "bare.ply")
    bare.export(tmp_path / "bare.stl")
    trimesh.PointCloud(bare.vertices).export(tmp_path / "cloud.ply")
    for name, reason in (("bare.ply", "texture-less"), ("bare.stl", "texture-less"),
                         ("cloud.ply", "point cloud")):
        with pytest.raises(ConfigError, match=reason) as info:
            build_world(WorldConfig(source=str(tmp_path / name)))
        assert name in str(info.value)


def test_missing_texture_and_material_files_are_named(tmp_path: Path) -> None:
    floor_quad_mesh(texture=HALF_DARK).export(tmp_path / "quad.obj")
    (tmp_path / "material_0.png").unlink()
    with pytest.raises(ConfigError, match="material_0.png.*does not exist"):
        build_world(WorldConfig(source=str(tmp_path / "quad.obj")))
    (tmp_path / "material.mtl").unlink()
    with pytest.raises(ConfigError, match="material library 'material.mtl' does not exist"):
        build_world(WorldConfig(source=str(tmp_path / "quad.obj")))


def test_missing_gltf_image_is_named(tmp_path: Path) -> None:
    (tmp_path / "scene.gltf").write_text('{"asset": {"version": "2.0"}, "images": '
                                         '[{"uri": "albedo.jpg"}]}')
    with pytest.raises(ConfigError, match="albedo.jpg"):
        build_world(WorldConfig(source=str(tmp_path / "scene.gltf")))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"scale": 0.0}, "world.scale"),
        ({"scale": -1.0}, "world.scale"),
        ({"scale": float("nan")}, "world.scale"),
        ({"source": ""}, "world.source"),
        ({"room_size": (10.0, 0.0, 3.0)}, "world.room_size"),
        ({"translation": (0.0, 0.0)}, "world.translation"),
    ],
)
def test_bad_world_config_names_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        WorldConfig(**kwargs)
    assert info.value.field == field
