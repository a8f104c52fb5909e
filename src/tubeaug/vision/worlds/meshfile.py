"""Textured mesh files (OBJ + MTL + images, PLY with vertex colours or textures, GLB/glTF) as
Worlds.

Everything about a file is checked before anything is rendered, and each problem raises one
:class:`~tubeaug.errors.ConfigError` for ``world.source`` that names the file and the reason.
Reconstruction tools export these formats (``docs/meshes.md``): Meshroom (OBJ + MTL + one texture
per UDIM tile, PNG/JPEG/EXR), COLMAP (PLY meshes with vertex colours after Poisson/Delaunay
meshing; its fused point cloud is not a mesh), OpenMVS (PLY with per-face ``texcoord`` and
``comment TextureFile`` lines, several textures selected by a per-face ``texnumber``; or OBJ),
Kimera-Semantics (PLY with vertex colours), photogrammetry apps and Blender (GLB, OBJ).

Appearance of a part, in order: a texture image with UVs (used unmodulated); else a uniform diffuse
colour (OBJ ``Kd``, glTF ``baseColorFactor``, which glTF defines as linear and is therefore
sRGB-encoded first); else vertex or face colours. Parts with none are drawn in grey with a warning;
a file with no appearance anywhere is refused. Texture images are read by
:mod:`tubeaug.vision.textures.image_files` (8/16-bit images and OpenEXR). UVs may lie outside
[0, 1]: the renderer repeats textures; a textured part whose faces all lie in one unit tile (a UDIM
tile, u in [k, k+1], v in [l, l+1]) has its UVs shifted into [0, 1], which renders the same and
keeps exports portable.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tubeaug.errors import one_line
from tubeaug.io import atomic_path, atomic_write_text
from tubeaug.vision.textures.image_files import (
    TextureReadError,
    linear_to_srgb,
    luminance_image,
    luminance_rgb,
    read_texture,
)
from tubeaug.vision.worlds.placement import apply
from tubeaug.vision.worlds.references import (
    MtlMaterial,
    check_gltf_references,
    fail,
    obj_materials,
    ply_texture_files,
)
from tubeaug.vision.worlds.world import World, WorldConfig, concatenate

if TYPE_CHECKING:
    import trimesh

FIELD = "world.source"
MESH_SUFFIXES = (".obj", ".ply", ".glb", ".gltf", ".off", ".stl")
# trimesh fills in this diffuse colour (102/255) when a file gives none; multiplying a texture by
# it would darken the image, so a texture is always used unmodulated.
_TRIMESH_DEFAULT_RGB = (102, 102, 102)


def check_mesh_file(path: Path) -> None:
    """Raise ConfigError unless ``path`` is a non-empty mesh file whose references all exist."""
    _references(path)


def _references(path: Path) -> tuple[dict[str, MtlMaterial], list[Path]]:
    """Check ``path`` (see :func:`check_mesh_file`); its OBJ materials and PLY texture files."""
    if not path.exists():
        raise fail(path, "does not exist")
    if not path.is_file():
        raise fail(path, "is not a file")
    if path.stat().st_size == 0:
        raise fail(path, "is empty")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise fail(path, f"unsupported format '{suffix}'; expected one of "
                         f"{', '.join(MESH_SUFFIXES)} (OBJ+MTL, PLY with vertex colours or a "
                         "texture, GLB)")
    if suffix == ".gltf":
        check_gltf_references(path)
    materials = obj_materials(path) if suffix == ".obj" else {}
    return materials, ply_texture_files(path) if suffix == ".ply" else []


class _Textures:
    """Texture images read once per file, as luminance."""

    def __init__(self, owner: Path) -> None:
        self.owner = owner
        self._cache: dict[Path, np.ndarray] = {}

    def read(self, path: Path) -> np.ndarray:
        if path not in self._cache:
            try:
                self._cache[path] = read_texture(path)
            except TextureReadError as e:
                raise fail(self.owner, f"texture '{path}' {e}") from None
        return self._cache[path]


def _obj_resolver(path: Path, materials: dict[str, MtlMaterial]
                  ) -> trimesh.resolvers.FilePathResolver:
    """A trimesh resolver that hands the OBJ loader one clean MTL: every material of every
    library, each with its name and Kd only.

    trimesh reads only the first ``mtllib``, drops a whole library over one ``Kd r`` (a single
    value, which the MTL format allows) and decodes every texture with Pillow (no EXR); this
    loader parses the MTLs itself (:mod:`~tubeaug.vision.worlds.references`) and reads the
    textures (:mod:`~tubeaug.vision.textures.image_files`), and uses trimesh for the faces and
    their materials.
    """
    import trimesh

    lines = []
    for m in materials.values():
        lines.append(f"newmtl {m.name}")
        if m.kd is not None:
            lines.append("Kd {:.9g} {:.9g} {:.9g}".format(*m.kd))
        lines.append("")
    clean = "\n".join(lines).encode()

    class _Resolver(trimesh.resolvers.FilePathResolver):
        def get(self, name: str) -> bytes:
            if name.lower().endswith(".mtl"):
                return clean
            return super().get(name)

    return _Resolver(str(path))


def _uniform(verts: np.ndarray, faces: np.ndarray, luminance: float) -> World:
    n = len(verts)
    return World(verts, faces, np.zeros((n, 2), np.float32), np.full(n, -1, np.int32),
                 np.full(n, float(np.clip(luminance, 0.0, 1.0)), np.float32), ())


def _textured(verts: np.ndarray, faces: np.ndarray, uv: np.ndarray, texture: np.ndarray
              ) -> World:
    """A textured part; UVs shifted into [0, 1] when all its faces lie in one unit tile."""
    uv = np.asarray(uv, dtype=np.float64)
    tiles = np.floor(uv[faces].mean(axis=1))
    if len(tiles) and np.all(tiles == tiles[0]):
        uv = uv - tiles[0]
    n = len(verts)
    return World(verts, faces, uv.astype(np.float32), np.zeros(n, np.int32),
                 np.ones(n, np.float32), (texture,))


def _subset(verts: np.ndarray, faces: np.ndarray, uv: np.ndarray, keep: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The faces ``keep`` (mask) with only the vertices they use."""
    sel = faces[keep]
    used, inverse = np.unique(sel, return_inverse=True)
    return verts[used], inverse.reshape(sel.shape).astype(np.int32), uv[used]


def _ply_parts(mesh: trimesh.Trimesh, uv: np.ndarray, path: Path, files: list[Path],
               textures: _Textures) -> list[World]:
    """The textured parts of a PLY naming ``files`` (OpenMVS: per-face ``texnumber``).

    Args:
        mesh: the PLY's mesh.
        uv: the texture coordinates of its vertices (its TextureVisuals' ``uv``).
        path: the PLY file.
        files: the texture files it names.
        textures: the cache the texture images are read through.
    """
    verts = np.asarray(mesh.vertices, np.float32)
    faces = np.asarray(mesh.faces, np.int32)
    uv = np.asarray(uv, np.float32)
    texnumber = None
    raw = mesh.metadata.get("_ply_raw", {}).get("face", {}).get("data")
    if len(files) > 1 and raw is not None:
        try:
            texnumber = np.asarray(raw["texnumber"]).reshape(-1).astype(np.int64)
        except (KeyError, ValueError, IndexError):
            texnumber = None
    if len(files) > 1 and texnumber is None:
        warnings.warn(f"{path}: names {len(files)} texture files but its faces have no "
                      f"'texnumber'; using the first, {files[0].name}", stacklevel=3)
    if texnumber is None:
        return [_textured(verts, faces, uv, textures.read(files[0]))]
    if len(texnumber) != len(faces):
        raise fail(path, f"has {len(texnumber)} face texture numbers for {len(faces)} faces")
    bad = (texnumber < 0) | (texnumber >= len(files))
    if np.any(bad):
        raise fail(path, f"face texnumber {int(texnumber[bad][0])} does not name one of its "
                         f"{len(files)} texture files")
    parts = []
    for t in np.unique(texnumber):
        v, f, u = _subset(verts, faces, uv, texnumber == t)
        parts.append(_textured(v, f, u, textures.read(files[int(t)])))
    return parts


def _material_part(mesh: trimesh.Trimesh, path: Path, material: MtlMaterial, textures: _Textures
                   ) -> World | None:
    """The part of an OBJ mesh drawn with an MTL material; None where it has no appearance."""
    verts = np.asarray(mesh.vertices, np.float32)
    faces = np.asarray(mesh.faces, np.int32)
    uv = getattr(mesh.visual, "uv", None)
    if material.map_kd is not None and uv is not None and len(uv) == len(verts):
        if material.ignored_options:
            warnings.warn(f"{path}: material '{material.name}' uses map_Kd options "
                          f"{', '.join(material.ignored_options)}, which are ignored",
                          stacklevel=3)
        return _textured(verts, faces, uv, textures.read(material.map_kd))
    if material.map_kd is not None:
        warnings.warn(f"{path}: material '{material.name}' has a texture but its "
                      f"{len(faces)} faces have no texture coordinates"
                      + ("; drawing its Kd colour" if material.kd is not None else ""),
                      stacklevel=3)
    if material.kd is not None:
        return _uniform(verts, faces, float(luminance_rgb(np.asarray(material.kd) * 255.0)))
    return None


def _part(mesh: trimesh.Trimesh, path: Path, materials: dict[str, MtlMaterial],
          ply_files: list[Path], textures: _Textures) -> tuple[list[World], str]:
    """The Worlds of one trimesh.Trimesh with their appearance, or ([], why) for none."""
    import trimesh

    verts = np.asarray(mesh.vertices, dtype=np.float32)
    faces = np.asarray(mesh.faces, dtype=np.int32)
    n = len(verts)
    visual = mesh.visual
    kind = getattr(visual, "kind", None)
    if isinstance(visual, trimesh.visual.TextureVisuals):
        material = visual.material
        uv = visual.uv
        has_uv = uv is not None and len(uv) == n
        if ply_files and has_uv:
            return _ply_parts(mesh, uv, path, ply_files, textures), ""
        name = getattr(material, "name", None)
        if name in materials:
            part = _material_part(mesh, path, materials[name], textures)
            return ([part], "") if part is not None else (
                [], f"its material '{name}' has neither map_Kd nor Kd")
        image = getattr(material, "image", None)
        if image is None:
            image = getattr(material, "baseColorTexture", None)
        if image is not None and has_uv:
            return [_textured(verts, faces, uv, luminance_image(image))], ""
        factor = getattr(material, "baseColorFactor", None)
        if isinstance(material, trimesh.visual.material.PBRMaterial) and image is None:
            # glTF: the factor is linear (white where absent), drawn sRGB-encoded
            linear = (np.ones(3) if factor is None else
                      np.asarray(factor, dtype=float).reshape(-1)[:3] / 255.0)
            display = np.rint(linear_to_srgb(linear) * 255.0)
            return [_uniform(verts, faces, float(luminance_rgb(display)))], ""
        return [], "it has a material but no texture image with UV coordinates"
    if kind == "vertex" and visual is not None:
        shade = luminance_rgb(visual.vertex_colors)
        return [World(verts, faces, np.zeros((n, 2), np.float32), np.full(n, -1, np.int32),
                      shade, ())], ""
    if kind == "face" and visual is not None:
        shade = np.repeat(luminance_rgb(visual.face_colors), 3)
        return [World(verts[faces.reshape(-1)], np.arange(3 * len(faces), dtype=np.int32)
                      .reshape(-1, 3), np.zeros((3 * len(faces), 2), np.float32),
                      np.full(3 * len(faces), -1, np.int32), shade, ())], ""
    return [], "it has neither a texture with UV coordinates nor vertex colours"


def _main_color(visual: object) -> tuple[int, ...]:
    """The uniform colour trimesh reports for a visual (its material's, when it has one)."""
    for owner in (visual, getattr(visual, "material", None)):
        color = getattr(owner, "main_color", None)
        if color is not None:
            return tuple(int(c) for c in np.asarray(color).reshape(-1)[:3])
    return _TRIMESH_DEFAULT_RGB


def _fit_texture(texture: np.ndarray, max_size: int) -> np.ndarray:
    h, w = texture.shape
    if max(h, w) <= max_size:
        return texture
    from PIL import Image

    k = max_size / max(h, w)
    size = (max(1, int(round(w * k))), max(1, int(round(h * k))))
    return np.asarray(Image.fromarray(texture).resize(size, Image.Resampling.BOX))


def dedupe_textures(world: World) -> World:
    """The same World with byte-identical textures stored once (e.g. a shared image file)."""
    index: dict[tuple, int] = {}
    remap: list[int] = []
    kept: list[np.ndarray] = []
    for t in world.textures:
        key = (t.shape, t.tobytes())
        if key not in index:
            index[key] = len(kept)
            kept.append(t)
        remap.append(index[key])
    if len(kept) == len(world.textures):
        return world
    lut = np.asarray(remap + [-1], dtype=np.int32)  # layer -1 stays -1
    return World(world.vertices, world.faces, world.uv, lut[world.layer], world.shade,
                 tuple(kept), world.name)


def load_mesh_world(cfg: WorldConfig) -> World:
    """Load ``cfg.source`` with trimesh and place it: p_world = M U p_file (``cfg.file_to_world``).

    Parts of a file without any appearance are kept with a uniform grey of their material colour
    (and a warning), so long as at least one part has a texture, a diffuse colour or vertex
    colours.

    Raises:
        ConfigError: missing, empty, unsupported or unreadable file; no triangles (e.g. a point
            cloud); no appearance anywhere; a texture image that does not exist or cannot be read.
    """
    import trimesh

    path = Path(cfg.source).expanduser()
    materials, ply_files = _references(path)
    suffix = path.suffix.lower()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            resolver = _obj_resolver(path, materials) if suffix == ".obj" else None
            scene = trimesh.load_scene(str(path), resolver=resolver)
        geometries = scene.dump()
    except Exception as e:  # trimesh raises many types for a non-mesh file
        raise fail(path, f"could not be read as a mesh ({one_line(e)})") from None
    meshes = [g for g in geometries if isinstance(g, trimesh.Trimesh) and len(g.faces) > 0]
    if not meshes:
        if not geometries:
            raise fail(path, f"contains no geometry: not a valid {path.suffix} mesh file")
        kinds = ", ".join(sorted({type(g).__name__ for g in geometries}))
        raise fail(path, f"contains no triangles (found {kinds}); a point cloud must be meshed "
                         "first (e.g. Poisson surface reconstruction)")
    textures = _Textures(path)
    parts, bare, why = [], [], ""
    for mesh in meshes:
        got, reason = _part(mesh, path, materials, ply_files, textures)
        if got:
            parts.extend(got)
        else:
            bare.append(mesh)
            why = reason
    if not parts:
        raise fail(path, f"is texture-less: {why}; the camera needs a texture (OBJ+MTL with "
                         "map_Kd images, GLB with a base colour texture), a diffuse colour "
                         "(MTL Kd) or vertex colours (PLY)")
    for mesh in bare:
        rgb = np.asarray(_main_color(mesh.visual))
        warnings.warn(f"{path}: a part with {len(mesh.faces)} triangles has no texture, colour "
                      "or vertex colours; drawing it in its material's uniform grey",
                      stacklevel=2)
        parts.append(_uniform(np.asarray(mesh.vertices, np.float32),
                              np.asarray(mesh.faces, np.int32), float(luminance_rgb(rgb))))
    world = dedupe_textures(concatenate(parts, name=path.name))
    verts = apply(cfg.file_to_world, world.vertices)
    textures_fit = tuple(_fit_texture(t, cfg.max_texture_size) for t in world.textures)
    if world.n_triangles > cfg.warn_triangles:
        warnings.warn(f"{path}: {world.n_triangles} triangles; the CPU rasteriser slows down with "
                      "the triangle count (measured rates: docs/vision.md); the renderer draws "
                      "only the cells inside each view, but decimating the mesh (e.g. in MeshLab "
                      "or Blender) is faster", stacklevel=2)
    return World(verts.astype(np.float32), world.faces, world.uv, world.layer, world.shade,
                 textures_fit, world.name)


def export_obj(world: World, directory: Path, stem: str = "world") -> Path:
    """Write ``world`` as OBJ + MTL + one PNG per texture into ``directory``; returns the OBJ.

    Untextured parts are written with a flat grey texture of their mean shade (OBJ has no
    standard vertex colours). Used to hand the same scene to other renderers (pybullet). Each
    file is written atomically (:func:`tubeaug.io.atomic_path`): a reader sees the old file or
    the complete new one.
    """
    from PIL import Image

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    obj, mtl = [f"mtllib {stem}.mtl"], []
    groups = sorted(set(world.layer.tolist()))
    for g in groups:
        name = f"{stem}_{g + 1}"
        if g >= 0:
            image = world.textures[g]
        else:
            mask = world.layer == -1
            image = np.full((4, 4), int(round(255 * float(world.shade[mask].mean()))), np.uint8)
        with atomic_path(directory / f"{name}.png") as tmp:
            Image.fromarray(image).save(tmp, format="PNG")
        mtl += [f"newmtl {name}", "Ka 1 1 1", "Kd 1 1 1", f"map_Kd {name}.png", ""]
    obj += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in world.vertices]
    obj += [f"vt {u:.6f} {v:.6f}" for u, v in world.uv]
    for g in groups:
        obj.append(f"usemtl {stem}_{g + 1}")
        sel = world.faces[world.layer[world.faces[:, 0]] == g] + 1
        obj += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in sel]
    atomic_write_text(directory / f"{stem}.mtl", "\n".join(mtl))
    return atomic_write_text(directory / f"{stem}.obj", "\n".join(obj) + "\n")
