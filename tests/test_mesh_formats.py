"""Users' mesh files: Meshroom (UDIM tiles in PNG/JPEG/EXR), OpenMVS (textured PLY and OBJ),
COLMAP (PLY with vertex colours), diffuse-only OBJ materials, glTF; what the renderer then sees."""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from tubeaug.errors import ConfigError
from tubeaug.vision.camera.pinhole import CameraConfig, camera_poses, project
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.textures.image_files import read_texture, srgb_to_linear
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.world import World, WorldConfig

HALF_DARK = np.vstack([np.full((32, 64), 30, np.uint8), np.full((32, 64), 220, np.uint8)])
HOVER = np.array([[0.0, 0.0, 1.0, 0, 0, 0, 0, 0]])  # 1 m above the origin, level
CAM = CameraConfig()


@pytest.fixture(scope="module")
def view() -> Iterator:
    """Render a World from 1 m above the origin, looking down (64 x 64)."""
    renderers: list[Renderer] = []

    def render(world: World) -> np.ndarray:
        r = Renderer(world, CAM, max_batch=4)
        renderers.append(r)
        return r.render_states(HOVER)[0]

    yield render
    for r in renderers:
        r.close()


def grey_at(img: np.ndarray, x: float, y: float) -> float:
    """Mean grey level of the 3 x 3 pixels where the floor point (x, y, 0) appears."""
    (u, v), _ = project(np.array([x, y, 0.0]), camera_poses(HOVER[0], CAM), CAM)
    c, r = int(round(u)), int(round(v))
    return float(img[r - 1:r + 2, c - 1:c + 2].mean())


def write_exr(path: Path, linear_rgb: np.ndarray) -> None:
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"RGB": np.ascontiguousarray(linear_rgb, np.float32)}) as f:
        f.write(str(path))


def three_level_texture(a: int, b: int, c: int, n: int = 64) -> np.ndarray:
    """Top half (v > 0.5) c; bottom half a on the left (u < 0.5), b on the right."""
    img = np.empty((n, n), np.uint8)
    img[: n // 2] = c
    img[n // 2:, : n // 2] = a
    img[n // 2:, n // 2:] = b
    return img


def save_texture(path: Path, grey: np.ndarray) -> None:
    """``grey`` as the display values of an image file of the suffix's format."""
    suffix = path.suffix.lower()
    if suffix == ".exr":  # linear floats whose sRGB encoding is ``grey``
        write_exr(path, np.repeat(srgb_to_linear(grey / 255.0)[..., None], 3, -1))
    elif suffix == ".png" and path.stem.endswith("16"):
        Image.fromarray(grey.astype(np.uint16) * 257).save(path)  # 16-bit grey PNG
    elif suffix in (".jpg", ".jpeg"):
        Image.fromarray(np.repeat(grey[..., None], 3, -1)).save(path, quality=95)
    else:
        Image.fromarray(np.repeat(grey[..., None], 3, -1)).save(path)


# tile -> (u offset, v offset, grey levels a, b, c, file name)
UDIM = {1001: (0, 0, (40, 90, 140), "texture_1001.png"),
        1002: (1, 0, (60, 110, 160), "texture_1002.jpg"),
        1011: (0, 1, (80, 130, 180), "texture_1011.exr"),
        1012: (1, 1, (100, 150, 200), "texture_1012_16.png")}


def write_meshroom_udim(folder: Path) -> Path:
    """A Meshroom-like texturedMesh.obj: a 2 x 2 m floor, one material and tile per quadrant.

    Tile (du, dv) covers x in [-1 + du, du], y in [-1 + dv, dv] with u = x + 1, v = y + 1, i.e.
    the UDIM convention: tile 1002 has u in [1, 2], tile 1011 v in [1, 2].
    """
    for _, (_, _, levels, name) in UDIM.items():
        save_texture(folder / name, three_level_texture(*levels))
    (folder / "texturedMesh.mtl").write_text("".join(
        f"newmtl TextureAtlas_{t}\nKa 0.6 0.6 0.6\nKd 0.6 0.6 0.6\nKs 0 0 0\nd 1.0\nillum 2\n"
        f"map_Kd {name}\n\n" for t, (_, _, _, name) in UDIM.items()))
    obj = ["# like Meshroom's Texturing node", "mtllib texturedMesh.mtl"]
    grid = [(x, y) for y in (-1, 0, 1) for x in (-1, 0, 1)]
    obj += [f"v {x} {y} 0" for x, y in grid]
    obj += [f"vt {x + 1} {y + 1}" for x, y in grid]  # UVs in the tiles' ranges
    obj.append("vn 0 0 1")
    for t, (du, dv, _, _) in UDIM.items():
        i = 1 + du + 3 * dv  # 1-based corner (bottom left) of the quadrant
        a, b, c, d = i, i + 1, i + 4, i + 3
        obj += [f"usemtl TextureAtlas_{t}", f"f {a}/{a}/1 {b}/{b}/1 {c}/{c}/1",
                f"f {a}/{a}/1 {c}/{c}/1 {d}/{d}/1"]
    path = folder / "texturedMesh.obj"
    path.write_text("\n".join(obj) + "\n")
    return path


def test_meshroom_udim_tiles_land_where_their_uvs_say(tmp_path: Path, view) -> None:
    w = build_world(WorldConfig(source=str(write_meshroom_udim(tmp_path))))
    assert w.n_triangles == 8 and len(w.textures) == 4
    assert w.uv.min() >= 0 and w.uv.max() <= 1  # each tile's UVs shifted into [0, 1]
    img = view(w)
    for t, (du, dv, (a, b, c), name) in UDIM.items():
        tol = 4 if name.endswith(".jpg") else 1
        x0, y0 = -1 + du, -1 + dv
        # (u, v) in the tile -> floor point; a at (0.25, 0.25), b at (0.75, 0.25), c at v = 0.75
        for (u, v), want in (((0.25, 0.25), a), ((0.75, 0.25), b), ((0.5, 0.75), c)):
            got = grey_at(img, x0 + u, y0 + v)
            assert abs(got - want) <= tol, f"tile {t} ({name}) at uv {(u, v)}: {got} != {want}"


def test_exr_is_srgb_encoded_before_luminance(tmp_path: Path) -> None:
    grey = np.array([[0, 1, 10, 50, 128, 200, 255]], np.uint8)
    save_texture(tmp_path / "ramp.exr", grey)
    save_texture(tmp_path / "ramp.png", grey)
    np.testing.assert_array_equal(read_texture(tmp_path / "ramp.exr"),
                                  read_texture(tmp_path / "ramp.png"))
    # linear 0.5 is display 188 (not 128); HDR values saturate; Rec. 601 weights after encoding
    rgb = np.array([[[0.5, 0.5, 0.5], [4.0, 4.0, 4.0], [1.0, 0.0, 0.0], [np.nan, 0.0, 0.0]]])
    write_exr(tmp_path / "mix.exr", rgb)
    np.testing.assert_array_equal(read_texture(tmp_path / "mix.exr"), [[188, 255, 76, 0]])


def test_16_bit_png_is_scaled_not_clipped(tmp_path: Path) -> None:
    Image.fromarray(np.full((4, 4), 40000, np.uint16)).save(tmp_path / "g16.png")
    assert Image.open(tmp_path / "g16.png").mode == "I;16"
    assert np.all(read_texture(tmp_path / "g16.png") == round(40000 / 257))


def test_unreadable_texture_is_named(tmp_path: Path) -> None:
    write_meshroom_udim(tmp_path)
    (tmp_path / "texture_1011.exr").write_bytes(b"not an EXR")
    with pytest.raises(ConfigError, match="texture_1011.exr.*not a readable OpenEXR") as info:
        build_world(WorldConfig(source=str(tmp_path / "texturedMesh.obj")))
    assert info.value.field == "world.source" and "texturedMesh.obj" in str(info.value)


def test_diffuse_only_materials_render_their_luminance(tmp_path: Path, view) -> None:
    (tmp_path / "flat.mtl").write_text("newmtl red\nKd 1.0 0.0 0.0\n\nnewmtl grey\nKd 0.5\n\n"
                                       "newmtl bare\nNs 10\n")
    obj = ["mtllib flat.mtl"]
    obj += [f"v {x} {y} 0" for x, y in ((-1, -1), (0, -1), (0, 1), (-1, 1), (1, -1), (1, 1))]
    obj += ["usemtl red", "f 1 2 3", "f 1 3 4", "usemtl grey", "f 2 5 6", "f 2 6 3"]
    (tmp_path / "flat.obj").write_text("\n".join(obj) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "drawn grey" warning: they have colours
        w = build_world(WorldConfig(source=str(tmp_path / "flat.obj")))
    assert w.textures == () and np.all(w.layer == -1)
    img = view(w)
    assert grey_at(img, -0.5, 0.0) == pytest.approx(0.299 * 255, abs=1)  # red, x < 0
    assert grey_at(img, 0.5, 0.0) == pytest.approx(0.5 * 255, abs=1)
    # a material with neither texture nor Kd is still grey with a warning, beside coloured parts
    obj.append("usemtl bare\nf 4 3 6")
    (tmp_path / "flat.obj").write_text("\n".join(obj) + "\n")
    with pytest.warns(UserWarning, match="uniform grey"):
        build_world(WorldConfig(source=str(tmp_path / "flat.obj")))


def test_textured_and_diffuse_parts_mix(tmp_path: Path, view) -> None:
    write_meshroom_udim(tmp_path)
    mtl = tmp_path / "texturedMesh.mtl"
    mtl.write_text(mtl.read_text().replace("map_Kd texture_1012_16.png\n", "Kd 0.2 0.2 0.2\n"))
    w = build_world(WorldConfig(source=str(tmp_path / "texturedMesh.obj")))
    assert len(w.textures) == 3 and np.sum(w.layer == -1) > 0
    img = view(w)
    assert grey_at(img, 0.5, 0.5) == pytest.approx(0.2 * 255, abs=1)  # the Kd quadrant
    assert grey_at(img, -0.75, -0.75) == pytest.approx(40, abs=1)  # a texture beside it


def write_openmvs_ply(path: Path, textures: list[str], texnumber: list[int] | None) -> None:
    """A binary PLY as OpenMVS's TextureMesh writes it: per-face texcoord, TextureFile comments.

    Two 1 x 2 m quads: x in [-1, 0] (faces 0, 1) and x in [0, 1] (faces 2, 3); u along +x,
    v along +y over each quad.
    """
    verts = np.array([[-1, -1, 0], [0, -1, 0], [0, 1, 0], [-1, 1, 0], [1, -1, 0], [1, 1, 0]],
                     "<f4")
    faces = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]], "<u4")
    tc = np.array([[0, 0, 1, 0, 1, 1], [0, 0, 1, 1, 0, 1]] * 2, "<f4")
    head = ["ply", "format binary_little_endian 1.0", "comment generated by OpenMVS-like test"]
    head += [f"comment TextureFile {t}" for t in textures]
    head += [f"element vertex {len(verts)}", "property float x", "property float y",
             "property float z", f"element face {len(faces)}",
             "property list uchar uint vertex_indices", "property list uchar float texcoord"]
    if texnumber is not None:
        head.append("property int texnumber")
    head.append("end_header")
    body = verts.tobytes()
    for k in range(len(faces)):
        body += (np.uint8(3).tobytes() + faces[k].tobytes() + np.uint8(6).tobytes()
                 + tc[k].tobytes())
        if texnumber is not None:
            body += np.int32(texnumber[k]).astype("<i4").tobytes()
    path.write_bytes(("\n".join(head) + "\n").encode() + body)


def test_openmvs_textured_ply(tmp_path: Path, view) -> None:
    Image.fromarray(HALF_DARK).convert("RGB").save(tmp_path / "scene_texture.png")
    write_openmvs_ply(tmp_path / "scene.ply", ["scene_texture.png"], None)
    w = build_world(WorldConfig(source=str(tmp_path / "scene.ply")))
    assert len(w.textures) == 1
    img = view(w)
    # the image's top rows (30) are v = 1, +y: in each quad the +y half is dark
    for x in (-0.5, 0.5):
        assert grey_at(img, x, 0.6) == pytest.approx(30, abs=1)
        assert grey_at(img, x, -0.6) == pytest.approx(220, abs=1)


def test_openmvs_ply_with_several_textures_uses_texnumber(tmp_path: Path, view) -> None:
    Image.fromarray(np.full((8, 8), 60, np.uint8)).save(tmp_path / "t0.png")
    save_texture(tmp_path / "t1.exr", np.full((8, 8), 170, np.uint8))
    write_openmvs_ply(tmp_path / "scene.ply", ["t0.png", "t1.exr"], [0, 0, 1, 1])
    w = build_world(WorldConfig(source=str(tmp_path / "scene.ply")))
    assert len(w.textures) == 2
    img = view(w)
    assert grey_at(img, -0.5, 0.3) == pytest.approx(60, abs=1)
    assert grey_at(img, 0.5, 0.3) == pytest.approx(170, abs=1)
    write_openmvs_ply(tmp_path / "bad.ply", ["t0.png", "t1.exr"], [0, 0, 2, 1])
    with pytest.raises(ConfigError, match="texnumber 2"):
        build_world(WorldConfig(source=str(tmp_path / "bad.ply")))
    write_openmvs_ply(tmp_path / "missing.ply", ["t0.png", "gone.png"], [0, 0, 1, 1])
    with pytest.raises(ConfigError, match="gone.png.*does not exist"):
        build_world(WorldConfig(source=str(tmp_path / "missing.ply")))


def test_openmvs_obj_export(tmp_path: Path, view) -> None:
    # TextureMesh --export-type obj: one material per texture, JPEG maps, v/vt faces
    Image.fromarray(HALF_DARK).convert("RGB").save(
        tmp_path / "scene_dense_mesh_texture_material_00_map_Kd.jpg", quality=95)
    (tmp_path / "scene_dense_mesh_texture.mtl").write_text(
        "newmtl material_00\nKa 1.000000 1.000000 1.000000\nKd 1.000000 1.000000 1.000000\n"
        "Ks 0.000000 0.000000 0.000000\nTr 1.000000\nillum 1\nNs 1.000000\n"
        "map_Kd scene_dense_mesh_texture_material_00_map_Kd.jpg\n")
    obj = ["mtllib scene_dense_mesh_texture.mtl", "usemtl material_00"]
    obj += [f"v {x} {y} 0" for x, y in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    obj += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1", "f 1/1 2/2 3/3", "f 1/1 3/3 4/4"]
    (tmp_path / "scene_dense_mesh_texture.obj").write_text("\n".join(obj) + "\n")
    img = view(build_world(WorldConfig(source=str(tmp_path / "scene_dense_mesh_texture.obj"))))
    assert grey_at(img, 0.0, 0.6) == pytest.approx(30, abs=4)
    assert grey_at(img, 0.0, -0.6) == pytest.approx(220, abs=4)


def write_colmap_ply(path: Path, rgb: tuple[int, int, int], normals: bool, ascii: bool) -> None:
    """A meshed PLY as COLMAP's poisson_mesher (normals) or delaunay_mesher writes it."""
    verts = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    faces = [[0, 1, 2], [0, 2, 3]]
    head = ["ply", "format ascii 1.0" if ascii else "format binary_little_endian 1.0",
            f"element vertex {len(verts)}", "property float x", "property float y",
            "property float z"]
    if normals:
        head += ["property float nx", "property float ny", "property float nz"]
    head += ["property uchar red", "property uchar green", "property uchar blue",
             f"element face {len(faces)}", "property list uchar int vertex_indices",
             "end_header"]
    if ascii:
        rows = [" ".join(f"{c:g}" for c in (*p, *([0, 0, 1] if normals else []))) + " "
                + " ".join(str(c) for c in rgb) for p in verts]
        rows += [f"3 {a} {b} {c}" for a, b, c in faces]
        path.write_text("\n".join(head + rows) + "\n")
        return
    body = b""
    for p in verts:
        body += np.asarray([*p, *([0, 0, 1] if normals else [])], "<f4").tobytes()
        body += np.asarray(rgb, np.uint8).tobytes()
    for f in faces:
        body += np.uint8(3).tobytes() + np.asarray(f, "<i4").tobytes()
    path.write_bytes(("\n".join(head) + "\n").encode() + body)


@pytest.mark.parametrize(("normals", "ascii"), [(True, False), (False, False), (False, True)])
def test_colmap_meshed_ply_vertex_colours(tmp_path: Path, view, normals: bool,
                                          ascii: bool) -> None:
    write_colmap_ply(tmp_path / "meshed.ply", (0, 255, 0), normals, ascii)
    w = build_world(WorldConfig(source=str(tmp_path / "meshed.ply")))
    assert w.textures == () and w.n_triangles == 2
    assert grey_at(view(w), 0.2, -0.3) == pytest.approx(0.587 * 255, abs=1)


def test_tiling_uvs_repeat_the_texture(tmp_path: Path, view) -> None:
    # u from 0 to 2 across the quad: the left/right halves of a texture appear twice
    lr = np.hstack([np.full((8, 8), 50, np.uint8), np.full((8, 8), 200, np.uint8)])
    Image.fromarray(lr).save(tmp_path / "lr.png")
    (tmp_path / "q.mtl").write_text("newmtl m\nmap_Kd lr.png\n")
    obj = ["mtllib q.mtl", "usemtl m"] + [f"v {x} {y} 0" for x, y in
                                          ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    obj += ["vt 0 0", "vt 2 0", "vt 2 1", "vt 0 1", "f 1/1 2/2 3/3", "f 1/1 3/3 4/4"]
    (tmp_path / "q.obj").write_text("\n".join(obj) + "\n")
    img = view(build_world(WorldConfig(source=str(tmp_path / "q.obj"))))
    for x, want in ((-0.75, 50), (-0.25, 200), (0.25, 50), (0.75, 200)):
        assert grey_at(img, x, 0.0) == pytest.approx(want, abs=2)


def test_map_kd_options_are_skipped_with_a_warning(tmp_path: Path) -> None:
    (tmp_path / "tex").mkdir()
    Image.fromarray(HALF_DARK).save(tmp_path / "tex" / "a.png")
    (tmp_path / "q.mtl").write_text("newmtl m\nmap_Kd -s 2 2 1 -clamp on tex\\a.png\n")
    obj = ["mtllib q.mtl", "usemtl m"] + [f"v {x} {y} 0" for x, y in
                                          ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    obj += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1", "f 1/1 2/2 3/3", "f 1/1 3/3 4/4"]
    (tmp_path / "q.obj").write_text("\n".join(obj) + "\n")
    with pytest.warns(UserWarning, match="-s, which are ignored"):
        w = build_world(WorldConfig(source=str(tmp_path / "q.obj")))
    np.testing.assert_array_equal(w.textures[0], HALF_DARK)


def test_gltf_is_read_as_stored_and_its_y_up_needs_up_y(tmp_path: Path, view) -> None:
    # a spec-conforming (y-up) GLB of a floor: Blender's export maps (x, y, z) to (x, z, -y)
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.fromarray(HALF_DARK).convert("RGB"))
    y_up = np.stack([v[:, 0], v[:, 2], -v[:, 1]], 1)
    trimesh.Trimesh(y_up, [[0, 1, 2], [0, 2, 3]], visual=visual,
                    process=False).export(tmp_path / "floor.glb")
    as_stored = build_world(WorldConfig(source=str(tmp_path / "floor.glb")))
    np.testing.assert_allclose(as_stored.vertices, y_up, atol=1e-6)  # trimesh does not convert
    w = build_world(WorldConfig(source=str(tmp_path / "floor.glb"), up="y"))
    np.testing.assert_allclose(w.vertices, v, atol=1e-6)
    img = view(w)
    assert grey_at(img, 0.0, 0.6) == pytest.approx(30, abs=2)  # v = 1 (dark) at +y, not mirrored
    assert grey_at(img, 0.0, -0.6) == pytest.approx(220, abs=2)


def test_gltf_base_colour_factor_is_linear(tmp_path: Path, view) -> None:
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    mat = trimesh.visual.material.PBRMaterial(baseColorFactor=[0.5, 0.5, 0.5, 1.0])
    trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], visual=trimesh.visual.TextureVisuals(material=mat),
                    process=False).export(tmp_path / "grey.glb")
    w = build_world(WorldConfig(source=str(tmp_path / "grey.glb")))
    # factor 128/255 (as trimesh stores it) is linear: displayed as sRGB 188, not 128
    assert grey_at(view(w), 0.0, 0.0) == pytest.approx(188, abs=1)
