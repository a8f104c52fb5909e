"""Textured mesh files (OBJ + MTL + images, PLY with vertex colours, GLB/glTF) as Worlds.

Everything about a file is checked before anything is rendered, and each problem raises one
:class:`~tubeaug.errors.ConfigError` for ``world.source`` that names the file and the reason.
Reconstruction tools export these formats: Meshroom (OBJ + MTL + texture atlases), COLMAP
(PLY meshes with vertex colours after Poisson/Delaunay meshing; its fused point cloud is not a
mesh), Kimera-Semantics (PLY with vertex colours), photogrammetry apps and Blender (GLB).
"""

from __future__ import annotations

import json
import shlex
import warnings
from pathlib import Path

import numpy as np

from tubeaug.dynamics.state import rotmat_from_euler
from tubeaug.errors import ConfigError
from tubeaug.vision.world import World, WorldConfig, concatenate

FIELD = "world.source"
MESH_SUFFIXES = (".obj", ".ply", ".glb", ".gltf", ".off", ".stl")
# trimesh fills in this diffuse colour (102/255) when a file gives none; multiplying a texture by
# it would darken the image, so a texture is always used unmodulated.
_TRIMESH_DEFAULT_RGB = (102, 102, 102)


def _fail(path: Path, reason: str) -> ConfigError:
    return ConfigError(FIELD, f"{path}: {reason}")


def _check_obj_references(path: Path) -> None:
    """Every ``mtllib`` of an OBJ and every texture map its materials name must exist."""
    text = path.read_text(errors="replace")
    for line in text.splitlines():
        tokens = line.split(None, 1)
        if len(tokens) != 2 or tokens[0] != "mtllib":
            continue
        mtl = path.parent / tokens[1].strip()
        if not mtl.is_file():
            raise _fail(path, f"material library '{tokens[1].strip()}' does not exist "
                              f"(looked for {mtl})")
        for mline in mtl.read_text(errors="replace").splitlines():
            mtok = mline.strip().split(None, 1)
            if len(mtok) != 2 or not mtok[0].lower().startswith("map_"):
                continue
            try:
                args = shlex.split(mtok[1], posix=True)
            except ValueError:
                args = mtok[1].split()
            image = mtok[1].strip() if not args else args[-1]
            if not (mtl.parent / image).is_file() and not (mtl.parent / mtok[1].strip()).is_file():
                raise _fail(path, f"material library '{mtl.name}' references texture '{image}', "
                                  f"which does not exist (looked for {mtl.parent / image})")


def _check_gltf_references(path: Path) -> None:
    """Every external buffer and image URI of a text glTF must exist."""
    try:
        doc = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as e:
        raise _fail(path, f"is not a valid glTF (JSON) file: {e}") from None
    for kind in ("buffers", "images"):
        for item in doc.get(kind, []):
            uri = item.get("uri")
            if uri and not uri.startswith("data:") and not (path.parent / uri).is_file():
                raise _fail(path, f"references {kind[:-1]} '{uri}', which does not exist "
                                  f"(looked for {path.parent / uri})")


def check_mesh_file(path: Path) -> None:
    """Raise ConfigError unless ``path`` is a non-empty mesh file whose references all exist."""
    if not path.exists():
        raise _fail(path, "does not exist")
    if not path.is_file():
        raise _fail(path, "is not a file")
    if path.stat().st_size == 0:
        raise _fail(path, "is empty")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise _fail(path, f"unsupported format '{suffix}'; expected one of "
                          f"{', '.join(MESH_SUFFIXES)} (OBJ+MTL, PLY with vertex colours, GLB)")
    if suffix == ".obj":
        _check_obj_references(path)
    elif suffix == ".gltf":
        _check_gltf_references(path)


def _luminance_image(image: object) -> np.ndarray:
    """A PIL image as a (H, W) uint8 luminance array (Rec. 601), row 0 at the top."""
    from PIL import Image

    if not isinstance(image, Image.Image):
        image = Image.fromarray(np.asarray(image))
    if image.mode in ("RGBA", "LA", "P", "PA"):
        image = image.convert("RGB")
    return np.asarray(image.convert("L"), dtype=np.uint8).copy()


def _luminance_rgb(rgb: np.ndarray) -> np.ndarray:
    """Rec. 601 luminance in [0, 1] of uint8 colours (..., >= 3)."""
    rgb = np.asarray(rgb, dtype=np.float32)[..., :3] / 255.0
    return rgb @ np.array([0.299, 0.587, 0.114], dtype=np.float32)


def _part(mesh: object, path: Path) -> tuple[World | None, str]:
    """A World of one trimesh.Trimesh with its appearance, or (None, why) when it has none."""
    import trimesh

    verts = np.asarray(mesh.vertices, dtype=np.float32)
    faces = np.asarray(mesh.faces, dtype=np.int32)
    n = len(verts)
    visual = mesh.visual
    kind = getattr(visual, "kind", None)
    if isinstance(visual, trimesh.visual.TextureVisuals):
        material = visual.material
        image = getattr(material, "image", None)
        if image is None:
            image = getattr(material, "baseColorTexture", None)
        uv = visual.uv
        if image is not None and uv is not None and len(uv) == n:
            return World(verts, faces, np.asarray(uv, dtype=np.float32), np.zeros(n, np.int32),
                         np.ones(n, np.float32), (_luminance_image(image),)), ""
        return None, "it has a material but no texture image with UV coordinates"
    if kind == "vertex":
        shade = _luminance_rgb(visual.vertex_colors)
        return World(verts, faces, np.zeros((n, 2), np.float32), np.full(n, -1, np.int32),
                     shade, ()), ""
    if kind == "face":
        shade = np.repeat(_luminance_rgb(visual.face_colors), 3)
        return World(verts[faces.reshape(-1)], np.arange(3 * len(faces), dtype=np.int32)
                     .reshape(-1, 3), np.zeros((3 * len(faces), 2), np.float32),
                     np.full(3 * len(faces), -1, np.int32), shade, ()), ""
    return None, "it has neither a texture with UV coordinates nor vertex colours"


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


def load_mesh_world(cfg: WorldConfig) -> World:
    """Load ``cfg.source`` with trimesh and place it: p_world = R (scale p_file) + translation.

    Parts of a file without any appearance are kept with a uniform grey of their material colour
    (and a warning), so long as at least one part has a texture or vertex colours.

    Raises:
        ConfigError: missing, empty, unsupported or unreadable file; no triangles (e.g. a point
            cloud); no texture or vertex colours anywhere; a texture image that does not exist.
    """
    import trimesh

    path = Path(cfg.source).expanduser()
    check_mesh_file(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = trimesh.load_scene(str(path))
        geometries = scene.dump()
    except Exception as e:  # trimesh raises many types for a non-mesh file
        raise _fail(path, f"could not be read as a mesh ({type(e).__name__}: {e})") from None
    meshes = [g for g in geometries if isinstance(g, trimesh.Trimesh) and len(g.faces) > 0]
    if not meshes:
        if not geometries:
            raise _fail(path, f"contains no geometry: not a valid {path.suffix} mesh file")
        kinds = ", ".join(sorted({type(g).__name__ for g in geometries}))
        raise _fail(path, f"contains no triangles (found {kinds}); a point cloud must be meshed "
                          "first (e.g. Poisson surface reconstruction)")
    parts, bare, why = [], [], ""
    for mesh in meshes:
        part, reason = _part(mesh, path)
        if part is None:
            bare.append(mesh)
            why = reason
        else:
            parts.append(part)
    if not parts:
        raise _fail(path, f"is texture-less: {why}; the camera needs a texture (OBJ+MTL with "
                          "map_Kd images, GLB with a base colour texture) or vertex colours (PLY)")
    for mesh in bare:
        rgb = np.asarray(_main_color(mesh.visual))
        warnings.warn(f"{path}: a part with {len(mesh.faces)} triangles has no texture or "
                      "vertex colours; drawing it in its material's uniform grey", stacklevel=2)
        n = len(mesh.vertices)
        parts.append(World(np.asarray(mesh.vertices, np.float32),
                           np.asarray(mesh.faces, np.int32), np.zeros((n, 2), np.float32),
                           np.full(n, -1, np.int32), np.full(n, _luminance_rgb(rgb), np.float32),
                           ()))
    world = concatenate(parts, name=path.name)
    r = rotmat_from_euler(*np.radians(np.asarray(cfg.rotation_deg, dtype=float)))
    verts = (cfg.scale * world.vertices.astype(float)) @ r.T + np.asarray(cfg.translation)
    textures = tuple(_fit_texture(t, cfg.max_texture_size) for t in world.textures)
    if world.n_triangles > cfg.warn_triangles:
        warnings.warn(f"{path}: {world.n_triangles} triangles; the CPU rasteriser slows down with "
                      f"the triangle count (about 5,600 images/s a core at 1 k triangles, 650 at "
                      "42 k); the renderer draws only the cells inside each view, but decimating "
                      "the mesh (e.g. in MeshLab or Blender) is faster", stacklevel=2)
    return World(verts.astype(np.float32), world.faces, world.uv, world.layer, world.shade,
                 textures, world.name)


def export_obj(world: World, directory: Path, stem: str = "world") -> Path:
    """Write ``world`` as OBJ + MTL + one PNG per texture into ``directory``; returns the OBJ.

    Untextured parts are written with a flat grey texture of their mean shade (OBJ has no
    standard vertex colours). Used to hand the same scene to other renderers (pybullet).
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
        Image.fromarray(image).save(directory / f"{name}.png")
        mtl += [f"newmtl {name}", "Ka 1 1 1", "Kd 1 1 1", f"map_Kd {name}.png", ""]
    obj += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in world.vertices]
    obj += [f"vt {u:.6f} {v:.6f}" for u, v in world.uv]
    for g in groups:
        obj.append(f"usemtl {stem}_{g + 1}")
        sel = world.faces[world.layer[world.faces[:, 0]] == g] + 1
        obj += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in sel]
    (directory / f"{stem}.mtl").write_text("\n".join(mtl))
    out = directory / f"{stem}.obj"
    out.write_text("\n".join(obj) + "\n")
    return out
